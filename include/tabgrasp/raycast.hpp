// Local cable reconstruction by ray casting (the paper's "local fast estimation"): every mask
// pixel of a reference view casts its ray; samples along it every `step` metres are kept when
// they project into the cable mask of the other views.
#pragma once

#include <algorithm>
#include <cstdint>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "tabgrasp/camera.hpp"
#include "tabgrasp/types.hpp"

namespace tabgrasp {

/// A binary mask viewed, not copied: row-major, `width * height` bytes, non-zero = cable.
struct MaskView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  bool at(int u, int v) const { return data[static_cast<std::size_t>(v) * width + u] != 0; }
};

/// An RGB image viewed, not copied: row-major, `width * height * 3` bytes.
struct ColourView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  const std::uint8_t* at(int u, int v) const {
    return data + 3 * (static_cast<std::size_t>(v) * width + u);
  }
};

template <typename Scalar>
struct RaycastOptions {
  Scalar near = Scalar(0.05);  ///< depth range in the reference camera (camera z), metres
  Scalar far = Scalar(0.6);
  Scalar step = Scalar(0.001);  ///< sample spacing along each ray, metres
  int min_views = -1;           ///< other views that must agree; -1 = all of them
  bool use_workspace = false;   ///< keep only samples inside [workspace_lower, workspace_upper]
  Vector3<Scalar> workspace_lower = Vector3<Scalar>::Zero();
  Vector3<Scalar> workspace_upper = Vector3<Scalar>::Zero();
  /// Photo-consistency: with colour images, a sample also needs `min_colour_views` other views
  /// whose pixel colour is within `colour_tolerance` (RGB distance, 0-441) of the reference
  /// pixel. Crossing cables of different colours then stop creating phantom points where
  /// their viewing rays meet; a vote rather than all views tolerates occlusions and shading.
  Scalar colour_tolerance = Scalar(60);
  int min_colour_views = 0;              ///< 0 = no colour test
  std::int64_t max_samples = 200000000;  ///< bound on ray samples tested in total
  int threads = 0;                       ///< 0 = one per hardware thread
};

template <typename Scalar>
struct RaycastResult {
  Points3<Scalar> points;  ///< (N, 3) kept samples, world frame
  Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> pixels;  ///< (N, 2) (u, v) in the ref view
  std::int64_t samples_tested = 0;
  bool budget_exhausted = false;  ///< true when max_samples stopped the casting early
};

namespace detail {

template <typename Scalar>
bool insideMask(const PinholeCamera<Scalar>& camera, const MaskView& mask,
                const Vector3<Scalar>& point) {
  const Eigen::Matrix<Scalar, 2, 1> pixel = camera.projectPoint(point);
  if (!camera.insideImage(pixel.x(), pixel.y())) return false;  // NaN is outside too
  const int u = static_cast<int>(std::lround(pixel.x()));
  const int v = static_cast<int>(std::lround(pixel.y()));
  return u >= 0 && v >= 0 && u < mask.width && v < mask.height && mask.at(u, v);
}

inline bool similarColour(const std::uint8_t* a, const std::uint8_t* b, int tolerance_squared) {
  int distance = 0;
  for (int c = 0; c < 3; ++c) distance += (int(a[c]) - int(b[c])) * (int(a[c]) - int(b[c]));
  return distance <= tolerance_squared;
}

template <typename Scalar>
int colourVotes(const std::vector<PinholeCamera<Scalar>>& cameras,
                const std::vector<ColourView>& colours, int reference, const std::uint8_t* seen,
                const Vector3<Scalar>& point, int tolerance_squared) {
  int votes = 0;
  for (int v = 0; v < static_cast<int>(cameras.size()); ++v) {
    if (v == reference) continue;
    const Eigen::Matrix<Scalar, 2, 1> pixel = cameras[v].projectPoint(point);
    if (!cameras[v].insideImage(pixel.x(), pixel.y())) continue;
    const int u =
        std::clamp<int>(static_cast<int>(std::lround(pixel.x())), 0, colours[v].width - 1);
    const int w =
        std::clamp<int>(static_cast<int>(std::lround(pixel.y())), 0, colours[v].height - 1);
    if (similarColour(seen, colours[v].at(u, w), tolerance_squared)) ++votes;
  }
  return votes;
}

/// Depth interval [first, last] (in steps from `near`) of a ray inside the workspace box:
/// the slab method, so samples outside the box are never generated. Empty: first > last.
template <typename Scalar>
std::pair<std::int64_t, std::int64_t> stepsInsideBox(const Vector3<Scalar>& origin,
                                                     const Vector3<Scalar>& per_depth,
                                                     const RaycastOptions<Scalar>& options,
                                                     std::int64_t steps_per_ray) {
  Scalar enter = options.near, leave = options.far;
  for (int axis = 0; axis < 3; ++axis) {
    const Scalar low = options.workspace_lower[axis], high = options.workspace_upper[axis];
    if (per_depth[axis] == Scalar(0)) {
      if (origin[axis] < low || origin[axis] > high) return {1, 0};
      continue;
    }
    Scalar t0 = (low - origin[axis]) / per_depth[axis];
    Scalar t1 = (high - origin[axis]) / per_depth[axis];
    if (t0 > t1) std::swap(t0, t1);
    enter = std::max(enter, t0);
    leave = std::min(leave, t1);
  }
  if (enter > leave) return {1, 0};
  const auto first = static_cast<std::int64_t>(std::ceil((enter - options.near) / options.step));
  const auto last = static_cast<std::int64_t>(std::floor((leave - options.near) / options.step));
  return {std::max<std::int64_t>(first, 0), std::min(last, steps_per_ray - 1)};
}

}  // namespace detail

template <typename Scalar>
RaycastResult<Scalar> reconstructLocal(const std::vector<PinholeCamera<Scalar>>& cameras,
                                       const std::vector<MaskView>& masks, int reference,
                                       const RaycastOptions<Scalar>& options = {},
                                       const std::vector<ColourView>& colours = {}) {
  const int n_views = static_cast<int>(cameras.size());
  detail::require(n_views >= 2, "ray casting needs at least two views");
  detail::require(static_cast<int>(masks.size()) == n_views, "one mask per camera is needed");
  detail::require(reference >= 0 && reference < n_views, "reference view index out of range");
  for (int v = 0; v < n_views; ++v) {
    detail::require(masks[v].data != nullptr, "mask data is missing");
    detail::require(masks[v].width == cameras[v].width() && masks[v].height == cameras[v].height(),
                    "mask " + std::to_string(v) + " does not match its camera's image size");
  }
  detail::require(options.step > Scalar(0) && std::isfinite(options.step), "step must be positive");
  detail::require(
      options.near > Scalar(0) && options.far > options.near && std::isfinite(options.far),
      "depth range must satisfy 0 < near < far");
  detail::require(
      options.min_views == -1 || (options.min_views >= 1 && options.min_views < n_views),
      "min_views must be -1 (all) or between 1 and the number of other views");
  detail::require(options.max_samples > 0, "max_samples must be positive");
  // The samples per ray must fit an int64 before max_samples can bound them.
  detail::require((options.far - options.near) / options.step < Scalar(1e15),
                  "depth range / step gives too many samples per ray");
  detail::require(options.min_colour_views >= 0 && options.min_colour_views < n_views,
                  "min_colour_views must be between 0 and the number of other views");
  const bool use_colour = options.min_colour_views > 0;
  if (use_colour) {
    detail::require(static_cast<int>(colours.size()) == n_views,
                    "the colour test needs one colour image per camera");
    for (int v = 0; v < n_views; ++v) {
      detail::require(colours[v].data != nullptr && colours[v].width == cameras[v].width() &&
                          colours[v].height == cameras[v].height(),
                      "colour image " + std::to_string(v) + " does not match its camera");
    }
    detail::require(options.colour_tolerance >= Scalar(0), "colour_tolerance must be >= 0");
  }
  // Only read with the colour test on, where the check above rules out NaN and -inf (their
  // square cast to int would be undefined); 442 > the largest RGB distance, sqrt(3) * 255.
  const Scalar tolerance =
      use_colour ? std::min<Scalar>(options.colour_tolerance, Scalar(442)) : Scalar(0);
  const int tolerance_squared = static_cast<int>(tolerance * tolerance);
  const int required = options.min_views == -1 ? n_views - 1 : options.min_views;
  const int may_refuse = n_views - 1 - required;

  const PinholeCamera<Scalar>& camera = cameras[reference];
  const MaskView& mask = masks[reference];
  std::vector<Eigen::Vector2i> mask_pixels;
  for (int v = 0; v < mask.height; ++v)
    for (int u = 0; u < mask.width; ++u)
      if (mask.at(u, v)) mask_pixels.emplace_back(u, v);

  // Depth is measured along the optical axis; the ray parameter per depth unit is 1 / cos.
  const Vector3<Scalar> axis = camera.T_world_camera().template block<3, 1>(0, 2);
  const std::int64_t steps_per_ray =
      static_cast<std::int64_t>(std::floor((options.far - options.near) / options.step)) + 1;
  std::int64_t rays = static_cast<std::int64_t>(mask_pixels.size());
  RaycastResult<Scalar> result;
  if (rays * steps_per_ray > options.max_samples) {
    rays = options.max_samples / steps_per_ray;
    result.budget_exhausted = true;
  }
  result.samples_tested = rays * steps_per_ray;

  const int hardware = std::max(1u, std::thread::hardware_concurrency());
  const int n_threads = static_cast<int>(std::clamp<std::int64_t>(
      options.threads > 0 ? options.threads : hardware, 1, std::max<std::int64_t>(rays, 1)));
  std::vector<std::vector<Vector3<Scalar>>> kept(n_threads);
  std::vector<std::vector<Eigen::Vector2i>> kept_pixels(n_threads);
  auto work = [&](int thread) {
    // Contiguous blocks keep the output in pixel order whatever the thread count.
    const std::int64_t begin = rays * thread / n_threads, end = rays * (thread + 1) / n_threads;
    for (std::int64_t r = begin; r < end; ++r) {
      const Eigen::Vector2i& pixel = mask_pixels[r];
      Eigen::Matrix<Scalar, 1, 2> uv(Scalar(pixel.x()), Scalar(pixel.y()));
      const Vector3<Scalar> direction = camera.rayDirections(uv).row(0).transpose();
      const Vector3<Scalar> per_depth = direction / direction.dot(axis);
      std::int64_t first = 0, last = steps_per_ray - 1;
      if (options.use_workspace) {
        std::tie(first, last) =
            detail::stepsInsideBox(camera.center(), per_depth, options, steps_per_ray);
      }
      const std::uint8_t* seen = use_colour ? colours[reference].at(pixel.x(), pixel.y()) : nullptr;
      for (std::int64_t k = first; k <= last; ++k) {
        const Scalar depth = options.near + options.step * Scalar(k);
        const Vector3<Scalar> point = camera.center() + depth * per_depth;
        if (options.use_workspace && ((point.array() < options.workspace_lower.array()).any() ||
                                      (point.array() > options.workspace_upper.array()).any())) {
          continue;  // rounding at the box faces
        }
        // Stop as soon as the verdict is known: most samples fail in the first view tested.
        int agreeing = 0, refusing = 0;
        for (int v = 0; v < n_views && agreeing < required && refusing <= may_refuse; ++v) {
          if (v == reference) continue;
          if (detail::insideMask(cameras[v], masks[v], point)) {
            ++agreeing;
          } else {
            ++refusing;
          }
        }
        if (agreeing >= required && use_colour &&
            detail::colourVotes(cameras, colours, reference, seen, point, tolerance_squared) <
                options.min_colour_views) {
          continue;
        }
        if (agreeing >= required) {
          kept[thread].push_back(point);
          kept_pixels[thread].push_back(pixel);
        }
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < n_threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& thread : pool) thread.join();

  std::size_t total = 0;
  for (const auto& part : kept) total += part.size();
  result.points.resize(static_cast<Eigen::Index>(total), 3);
  result.pixels.resize(static_cast<Eigen::Index>(total), 2);
  Eigen::Index row = 0;
  for (int t = 0; t < n_threads; ++t) {
    for (std::size_t i = 0; i < kept[t].size(); ++i, ++row) {
      result.points.row(row) = kept[t][i].transpose();
      result.pixels.row(row) = kept_pixels[t][i].transpose();
    }
  }
  return result;
}

}  // namespace tabgrasp
