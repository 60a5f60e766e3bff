// Local cable reconstruction by ray casting (the paper's "local fast estimation"): every mask
// pixel of a reference view casts its ray; samples along it every `step` metres are kept when
// they project into the cable mask of the other views.
#pragma once

#include <algorithm>
#include <cstdint>
#include <thread>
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

template <typename Scalar>
struct RaycastOptions {
  Scalar near = Scalar(0.05);  ///< depth range in the reference camera (camera z), metres
  Scalar far = Scalar(0.6);
  Scalar step = Scalar(0.001);  ///< sample spacing along each ray, metres
  int min_views = -1;           ///< other views that must agree; -1 = all of them
  bool use_workspace = false;   ///< keep only samples inside [workspace_lower, workspace_upper]
  Vector3<Scalar> workspace_lower = Vector3<Scalar>::Zero();
  Vector3<Scalar> workspace_upper = Vector3<Scalar>::Zero();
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

}  // namespace detail

template <typename Scalar>
RaycastResult<Scalar> reconstructLocal(const std::vector<PinholeCamera<Scalar>>& cameras,
                                       const std::vector<MaskView>& masks, int reference,
                                       const RaycastOptions<Scalar>& options = {}) {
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
  const int required = options.min_views == -1 ? n_views - 1 : options.min_views;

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
      const Scalar per_depth = Scalar(1) / direction.dot(axis);
      for (std::int64_t k = 0; k < steps_per_ray; ++k) {
        const Scalar depth = options.near + options.step * Scalar(k);
        const Vector3<Scalar> point = camera.center() + depth * per_depth * direction;
        if (options.use_workspace && ((point.array() < options.workspace_lower.array()).any() ||
                                      (point.array() > options.workspace_upper.array()).any())) {
          continue;
        }
        int agreeing = 0;
        for (int v = 0; v < n_views && agreeing < required; ++v) {
          if (v != reference && detail::insideMask(cameras[v], masks[v], point)) ++agreeing;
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
