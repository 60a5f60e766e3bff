// Fuzzes traceCables (tracing.hpp): clouds of jittered polylines (cables), blobs, duplicates
// and stray or extreme points, with fuzzed options. Invariants: every per-point output has N
// entries; labels name a cable or -1; obstacle_indices are exactly the -1 points, ascending;
// each cable's indices are ascending, labelled with its index and disjoint from the others';
// cables come by decreasing point count; centre lines and splines are finite; eigenvalues
// descend and directions are unit vectors or zero.
#include <algorithm>

#include "fuzz_common.hpp"
#include "tabgrasp/tracing.hpp"

using tabgrasp::Points3;
using tabgrasp::Vector3;
namespace fz = tabgrasp::fuzz;

namespace {

Points3<double> pickCloud(FuzzedDataProvider& data) {
  std::vector<Vector3<double>> points;
  const int parts = data.ConsumeIntegralInRange<int>(1, 4);
  for (int p = 0; p < parts && points.size() < 600; ++p) {
    const std::uint8_t kind = data.ConsumeIntegral<std::uint8_t>();
    if (kind < 160) {  // a cable: a polyline of 1-3 pieces sampled every ~1 mm with jitter
      Vector3<double> at = fz::pickVector(data, 0.05);
      const int pieces = data.ConsumeIntegralInRange<int>(1, 3);
      const double jitter = data.ConsumeFloatingPointInRange<double>(0.0, 0.003);
      for (int k = 0; k < pieces; ++k) {
        Vector3<double> direction = fz::pickVector(data, 1.0);
        if (!(direction.norm() > 0) || !direction.allFinite()) direction = Vector3<double>::UnitX();
        direction.normalize();
        const int count = data.ConsumeIntegralInRange<int>(0, 150);
        const double spacing = data.ConsumeFloatingPointInRange<double>(0.0002, 0.003);
        for (int i = 0; i < count; ++i, at += spacing * direction) {
          Vector3<double> offset;
          for (int a = 0; a < 3; ++a) offset(a) = data.ConsumeFloatingPointInRange(-jitter, jitter);
          points.push_back(at + offset);
        }
      }
    } else if (kind < 200) {  // a blob
      const Vector3<double> centre = fz::pickVector(data, 0.05);
      const double radius = fz::pickPositive(data, 0.005);
      const int count = data.ConsumeIntegralInRange<int>(0, 80);
      for (int i = 0; i < count; ++i) points.push_back(fz::pickVector(data, radius, centre));
    } else {  // strays, duplicates, special values
      const Points3<double> strays = fz::pickPoints(data, 40, 0.1);
      for (Eigen::Index i = 0; i < strays.rows(); ++i) points.push_back(strays.row(i));
    }
  }
  Points3<double> cloud(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) cloud.row(Eigen::Index(i)) = points[i];
  return cloud;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  FuzzedDataProvider data(bytes, size);
  const Points3<double> cloud = pickCloud(data);
  tabgrasp::TracingOptions<double> o;
  if (data.ConsumeBool()) {
    auto maybe = [&](double* value) {
      if (data.ConsumeIntegral<std::uint8_t>() < 48) *value = fz::pickPositive(data, *value);
    };
    maybe(&o.radius), maybe(&o.ratio), maybe(&o.core_radius), maybe(&o.cone_angle);
    maybe(&o.crossing_cone_angle), maybe(&o.crossing_share), maybe(&o.group_radius);
    maybe(&o.direction_agreement), maybe(&o.max_gap), maybe(&o.max_link_angle);
    maybe(&o.tangent_window), maybe(&o.spacing), maybe(&o.min_cable_length);
    if (data.ConsumeBool()) o.min_neighbours = data.ConsumeIntegralInRange<int>(0, 30);
    if (data.ConsumeBool()) o.min_segment_points = data.ConsumeIntegralInRange<int>(0, 30);
    if (data.ConsumeBool()) o.max_points = data.ConsumeIntegralInRange<std::int64_t>(0, 2000);
  }
  tabgrasp::TracingResult<double> result;
  if (!fz::acceptsInput([&] { result = tabgrasp::traceCables<double>(cloud, o); })) return 0;

  const std::size_t n = static_cast<std::size_t>(cloud.rows());
  FUZZ_CHECK(result.labels.size() == n && result.kinds.size() == n &&
                 result.linearity.size() == n && std::size_t(result.eigenvalues.rows()) == n &&
                 std::size_t(result.directions.rows()) == n,
             "per-point outputs do not have N = %zu entries", n);
  const int n_cables = static_cast<int>(result.cables.size());
  std::vector<std::int64_t> obstacles;
  // Squares of coordinates beyond 1e154 overflow: the local PCA of such clouds is not checked.
  const bool moderate = fz::largestMagnitude(cloud) < 1e100;
  for (std::size_t i = 0; i < n; ++i) {
    FUZZ_CHECK(result.labels[i] >= -1 && result.labels[i] < n_cables, "label %d of point %zu",
               result.labels[i], i);
    if (result.labels[i] == -1) obstacles.push_back(std::int64_t(i));
    if (!moderate) continue;
    const Eigen::Vector3d e = result.eigenvalues.row(i).transpose();
    FUZZ_CHECK(e.allFinite() && e(0) >= e(1) && e(1) >= e(2), "eigenvalues of point %zu", i);
    const double norm = result.directions.row(i).norm();
    FUZZ_CHECK(norm == 0 || std::abs(norm - 1) < 1e-6, "direction of point %zu has norm %g", i,
               norm);
  }
  FUZZ_CHECK(obstacles == result.obstacle_indices, "obstacle_indices are not the -1 labels");
  std::size_t assigned = 0;
  for (int c = 0; c < n_cables; ++c) {
    const auto& cable = result.cables[c];
    FUZZ_CHECK(std::is_sorted(cable.indices.begin(), cable.indices.end()), "cable %d indices", c);
    for (std::int64_t i : cable.indices) {
      FUZZ_CHECK(i >= 0 && std::size_t(i) < n && result.labels[i] == c,
                 "cable %d holds point %lld labelled otherwise", c, (long long)i);
    }
    assigned += cable.indices.size();
    FUZZ_CHECK(c == 0 || result.cables[c - 1].indices.size() >= cable.indices.size(),
               "cables not by decreasing point count");
    FUZZ_CHECK(cable.centerline.rows() >= 2 && cable.centerline.allFinite(), "cable %d centre line",
               c);
    FUZZ_CHECK(cable.spline.controlPoints().allFinite() && cable.spline.evaluate(0.5).allFinite(),
               "cable %d spline", c);
  }
  FUZZ_CHECK(assigned + obstacles.size() == n, "points neither on a cable nor obstacles");
  return 0;
}
