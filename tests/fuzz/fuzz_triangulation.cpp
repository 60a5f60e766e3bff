// Fuzzes triangulate and triangulateRobust (triangulation.hpp): N points seen in V views.
// Invariants: the result has the documented shapes; a point reported OK is finite, lies in
// front of every view (triangulateRobust: of every inlier view; one behind a left-out view has
// a NaN error there) and reprojects with exactly the reported error; a robust OK point is
// agreed on by at least two views, each within inlier_px.
#include "fuzz_common.hpp"
#include "tabgrasp/triangulation.hpp"

using tabgrasp::Points2;
using tabgrasp::Points3;
using tabgrasp::Vector3;
namespace fz = tabgrasp::fuzz;

namespace {

// Which views a result's OK point must lie in front of: every view for triangulate, the
// inlier views for triangulateRobust (status describes the solve from those; a view it left
// out may see the point behind it, see RobustTriangulationResult).
bool mustSee(const tabgrasp::TriangulationResult<double>&, Eigen::Index, Eigen::Index) {
  return true;
}
bool mustSee(const tabgrasp::RobustTriangulationResult<double>& result, Eigen::Index i,
             Eigen::Index v) {
  return result.inliers(i, v);
}

template <typename Result>
void checkResult(const std::vector<tabgrasp::PinholeCamera<double>>& cameras,
                 const Points2<double>& pixels, const Result& result) {
  const Eigen::Index n_views = static_cast<Eigen::Index>(cameras.size());
  const Eigen::Index n = pixels.rows() / n_views;
  FUZZ_CHECK(result.points.rows() == n && result.linear_points.rows() == n, "rows");
  FUZZ_CHECK(result.reprojection_error.rows() == n && result.reprojection_error.cols() == n_views,
             "reprojection_error shape");
  FUZZ_CHECK(static_cast<Eigen::Index>(result.status.size()) == n, "status size");
  for (Eigen::Index i = 0; i < n; ++i) {
    if (result.status[i] != tabgrasp::TriangulationStatus::kOk) continue;
    const Vector3<double> point = result.points.row(i).transpose();
    FUZZ_CHECK(point.allFinite(), "point %ld is OK but not finite", long(i));
    for (Eigen::Index v = 0; v < n_views; ++v) {
      const bool in_front = cameras[v].toCamera(point).z() > 0;
      FUZZ_CHECK(in_front || !mustSee(result, i, v), "OK point %ld behind view %ld", long(i),
                 long(v));
      FUZZ_CHECK(in_front || std::isnan(result.reprojection_error(i, v)),
                 "point %ld behind view %ld has a finite reprojection error", long(i), long(v));
      const double error =
          (cameras[v].projectPoint(point) - pixels.row(v * n + i).transpose()).norm();
      const double reported = result.reprojection_error(i, v);
      FUZZ_CHECK(error == reported || (std::isnan(error) && std::isnan(reported)),
                 "point %ld view %ld: reprojects at %g px, reported %g", long(i), long(v), error,
                 reported);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  FuzzedDataProvider data(bytes, size);
  const int n_views = data.ConsumeIntegralInRange<int>(0, 8);
  std::vector<tabgrasp::PinholeCamera<double>> cameras;
  if (!fz::acceptsInput([&] { cameras = fz::pickCameras(data, n_views, 0.4, 640); })) return 0;
  // Pixels: projections of points near the origin (with noise, or a wrong view), or raw values.
  const Points3<double> world = fz::pickPoints(data, 12, 0.1);
  const Eigen::Index n = world.rows();
  Points2<double> pixels(n * n_views + (data.ConsumeIntegral<std::uint8_t>() < 4 ? 1 : 0), 2);
  pixels.setZero();
  for (Eigen::Index v = 0; v < n_views; ++v) {
    for (Eigen::Index i = 0; i < n; ++i) {
      const std::uint8_t kind = data.ConsumeIntegral<std::uint8_t>();
      Eigen::Vector2d pixel;
      if (kind < 24) {
        pixel << fz::pickScalar(data, 1000.0), fz::pickScalar(data, 1000.0);
      } else {
        pixel = cameras[v].projectPoint(world.row(i).transpose());
        if (kind < 96)
          pixel += Eigen::Vector2d(data.ConsumeFloatingPointInRange<double>(-3, 3),
                                   data.ConsumeFloatingPointInRange<double>(-3, 3));
        if (!pixel.allFinite()) pixel.setConstant(data.ConsumeFloatingPointInRange<double>(0, 640));
      }
      pixels.row(v * n + i) = pixel.transpose();
    }
  }
  tabgrasp::TriangulationOptions<double> options;
  if (data.ConsumeBool()) {
    options.max_iterations = data.ConsumeIntegralInRange<int>(-1, 30);
    options.min_ray_angle = data.ConsumeFloatingPointInRange<double>(0.0, 0.1);
    options.step_tolerance = fz::pickPositive(data, 1e-12);
  }
  if (data.ConsumeBool()) {
    tabgrasp::TriangulationResult<double> result;
    if (!fz::acceptsInput([&] { result = tabgrasp::triangulate(cameras, pixels, options); })) {
      return 0;
    }
    checkResult(cameras, pixels, result);
  } else {
    const double inlier_px = fz::pickPositive(data, 2.0);
    const double min_pair_angle = data.ConsumeBool() ? 0.0 : fz::pickScalar(data, 0.2);
    tabgrasp::RobustTriangulationResult<double> result;
    if (!fz::acceptsInput([&] {
          result = tabgrasp::triangulateRobust(cameras, pixels, inlier_px, options, min_pair_angle);
        })) {
      return 0;
    }
    checkResult(cameras, pixels, result);
    FUZZ_CHECK(result.inliers.rows() == n && result.inliers.cols() == n_views, "inliers shape");
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!result.ok(i)) continue;
      FUZZ_CHECK(result.inliers.row(i).count() >= 2, "robust OK point %ld has < 2 views", long(i));
      for (Eigen::Index v = 0; v < n_views; ++v) {
        FUZZ_CHECK(!result.inliers(i, v) || result.reprojection_error(i, v) <= inlier_px,
                   "inlier view %ld of point %ld is %g px off (inlier_px %g)", long(v), long(i),
                   result.reprojection_error(i, v), inlier_px);
      }
    }
  }
  return 0;
}
