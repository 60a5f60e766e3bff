// Google Benchmark timings of the C++ kernels on the sizes the issues name.
#include <benchmark/benchmark.h>

#include <random>
#include <tabgrasp/tabgrasp.hpp>

using namespace tabgrasp;

namespace {

std::vector<PinholeCamera<double>> frontCameras(int count) {
  Matrix3<double> K;
  K << 600, 0, 319.5, 0, 600, 239.5, 0, 0, 1;
  std::vector<PinholeCamera<double>> cameras;
  for (int i = 0; i < count; ++i) {
    const double angle = -0.26 + 0.52 * i / std::max(1, count - 1);  // 30 degrees overall
    const Vector3<double> eye(0.3 * std::sin(angle), -0.3 * std::cos(angle), 0.02);
    const Vector3<double> forward = (-eye).normalized();
    const Vector3<double> right = forward.cross(Vector3<double>::UnitZ()).normalized();
    Matrix4<double> T = Matrix4<double>::Identity();
    T.block<3, 1>(0, 0) = right;
    T.block<3, 1>(0, 1) = forward.cross(right);
    T.block<3, 1>(0, 2) = forward;
    T.block<3, 1>(0, 3) = eye;
    cameras.emplace_back(K, T, 640, 480);
  }
  return cameras;
}

/// Points scattered 1 mm around 30 wavy cables spread over a 40 x 10 x 10 cm switch front.
Points3<double> cableCloud(int n, unsigned seed) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.001);
  Points3<double> points(n, 3);
  for (int i = 0; i < n; ++i) {
    const double t = uniform(generator);
    const int cable = i % 30;
    points.row(i) << 0.4 * t - 0.2 + noise(generator),
        -0.05 + 0.03 * std::sin(5 * t + cable) + noise(generator),
        0.1 * cable / 30.0 - 0.05 + 0.01 * std::cos(7 * t) + noise(generator);
  }
  return points;
}

void BM_Triangulate(benchmark::State& state) {
  const auto cameras = frontCameras(static_cast<int>(state.range(1)));
  const int n = static_cast<int>(state.range(0));
  const Points3<double> points = cableCloud(n, 1) * 0.25;
  Points2<double> pixels(cameras.size() * n, 2);
  std::mt19937 generator(2);
  std::normal_distribution<double> noise(0.0, 0.5);
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    pixels.middleRows(v * n, n) = cameras[v].project(points);
  }
  for (int i = 0; i < pixels.rows(); ++i)
    pixels.row(i) += Eigen::RowVector2d(noise(generator), noise(generator));
  for (auto _ : state) benchmark::DoNotOptimize(triangulate(cameras, pixels));
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Triangulate)->Args({10000, 2})->Args({10000, 6})->Unit(benchmark::kMillisecond);

void BM_KDTreeRadius(benchmark::State& state) {
  const Points3<double> points = cableCloud(50000, 3);
  const KDTree<double> tree(points);
  const Points3<double> queries = points.topRows(1000);
  for (auto _ : state) benchmark::DoNotOptimize(tree.radiusBatch(queries, 0.015));
  state.SetItemsProcessed(state.iterations() * queries.rows());
}
BENCHMARK(BM_KDTreeRadius)->Unit(benchmark::kMillisecond);

void BM_KDTreeBuild(benchmark::State& state) {
  const Points3<double> points = cableCloud(50000, 3);
  for (auto _ : state) {
    KDTree<double> tree(points);
    benchmark::DoNotOptimize(tree.size());
  }
}
BENCHMARK(BM_KDTreeBuild)->Unit(benchmark::kMillisecond);

void BM_SplineFit(benchmark::State& state) {
  Points3<double> points(200, 3);
  for (int i = 0; i < 200; ++i) points.row(i) << 0.001 * i, 0.01 * std::sin(0.05 * i), 0.0;
  for (auto _ : state) benchmark::DoNotOptimize(CubicSpline3<double>::fit(points));
}
BENCHMARK(BM_SplineFit)->Unit(benchmark::kMicrosecond);

void BM_PlanAcrossCables(benchmark::State& state) {
  const Vector3<double> goal(0, -0.05, -0.01), box(0.01, 0.03, 0.006);
  const Vector3<double> start = goal + Vector3<double>(0, -0.03, 0.015);
  Points3<double> cables(4 * 81, 3);
  for (int c = 0; c < 4; ++c)
    for (int i = 0; i < 81; ++i)
      cables.row(c * 81 + i) << -0.04 + 0.001 * i, goal.y() - 0.012 - 0.004 * c,
          goal.z() + 0.002 * c;
  const Points3<double> none(0, 3);
  for (auto _ : state)
    benchmark::DoNotOptimize(planPregrasp<double>(none, cables, start, goal, goal, box));
}
BENCHMARK(BM_PlanAcrossCables)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
