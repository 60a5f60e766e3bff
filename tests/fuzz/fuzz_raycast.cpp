// Fuzzes reconstructLocal (raycast.hpp): small masks and colour images, 2-4 cameras (repeated
// poses, random rotations), depth ranges and steps from sane to absurd, workspace boxes,
// vote counts, sample budgets. Invariants: points and pixels agree in count; the samples
// tested stay within max_samples; every kept point is finite, lies in the depth range of the
// reference camera and inside the workspace box, comes from a mask pixel of the reference
// view, projects into the masks of at least the required number of other views and onto the
// ray of its pixel.
#include "fuzz_common.hpp"
#include "tabgrasp/raycast.hpp"

using tabgrasp::Vector3;
namespace fz = tabgrasp::fuzz;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  FuzzedDataProvider data(bytes, size);
  const int n_views = data.ConsumeIntegralInRange<int>(1, 4);
  std::vector<tabgrasp::PinholeCamera<double>> cameras;
  if (!fz::acceptsInput([&] { cameras = fz::pickCameras(data, n_views, 0.3, 24); })) return 0;
  // Masks: mostly full or empty rows so that views agree often enough to keep points.
  std::vector<std::vector<std::uint8_t>> mask_bytes(n_views), colour_bytes(n_views);
  std::vector<tabgrasp::MaskView> masks;
  std::vector<tabgrasp::ColourView> colours;
  for (int v = 0; v < n_views; ++v) {
    const int w = cameras[v].width(), h = cameras[v].height();
    const std::uint8_t density = data.ConsumeIntegral<std::uint8_t>();
    mask_bytes[v].resize(static_cast<std::size_t>(w) * h);
    for (auto& b : mask_bytes[v]) b = data.ConsumeIntegral<std::uint8_t>() < density;
    colour_bytes[v].resize(3 * mask_bytes[v].size());
    const std::uint8_t base = data.ConsumeIntegral<std::uint8_t>();
    for (auto& b : colour_bytes[v]) b = base + data.ConsumeIntegralInRange<int>(0, 40);
    // A mask of the wrong size, or none, sometimes.
    const std::uint8_t wrong = data.ConsumeIntegral<std::uint8_t>();
    masks.push_back({wrong < 4 ? nullptr : mask_bytes[v].data(), w - (wrong == 4), h});
    colours.push_back({colour_bytes[v].data(), w, h - (wrong == 5)});
  }
  tabgrasp::RaycastOptions<double> options;
  options.near = data.ConsumeBool() ? 0.05 : fz::pickPositive(data, 0.05);
  options.far = data.ConsumeBool() ? 0.6 : fz::pickPositive(data, 0.6);
  options.step = data.ConsumeBool() ? 0.002 : fz::pickPositive(data, 0.002);
  options.min_views = data.ConsumeIntegralInRange<int>(-2, n_views);
  options.max_samples = data.ConsumeBool() ? data.ConsumeIntegralInRange<std::int64_t>(-1, 200000)
                                           : data.ConsumeIntegral<std::int64_t>();
  // The fuzzer's time: never more than 200000 samples tested per input.
  if (options.max_samples > 200000) options.max_samples = 200000;
  options.threads = data.ConsumeIntegralInRange<int>(1, 2);
  options.use_workspace = data.ConsumeBool();
  if (options.use_workspace) {
    options.workspace_lower = fz::pickVector(data, 0.3);
    options.workspace_upper = options.workspace_lower + fz::pickVector(data, 0.3).cwiseAbs();
    if (data.ConsumeIntegral<std::uint8_t>() < 16)
      options.workspace_upper = fz::pickVector(data, 1);
  }
  options.min_colour_views = data.ConsumeIntegralInRange<int>(-1, n_views);
  options.colour_tolerance = fz::pickPositive(data, 30.0);
  const int reference = data.ConsumeIntegralInRange<int>(-1, n_views);

  tabgrasp::RaycastResult<double> result;
  if (!fz::acceptsInput([&] {
        result = tabgrasp::reconstructLocal(cameras, masks, reference, options, colours);
      })) {
    return 0;
  }
  FUZZ_CHECK(result.points.rows() == result.pixels.rows(), "points and pixels differ in count");
  FUZZ_CHECK(result.samples_tested >= 0 && result.samples_tested <= options.max_samples,
             "samples_tested %lld, max_samples %lld", (long long)result.samples_tested,
             (long long)options.max_samples);
  FUZZ_CHECK(result.points.rows() <= result.samples_tested, "more points than samples");
  const auto& camera = cameras[reference];
  const int required = options.min_views == -1 ? n_views - 1 : options.min_views;
  for (Eigen::Index i = 0; i < result.points.rows(); ++i) {
    const Vector3<double> point = result.points.row(i).transpose();
    FUZZ_CHECK(point.allFinite(), "point %ld not finite", long(i));
    const double depth = camera.toCamera(point).z();
    const double slack = 1e-9 * (1 + options.far);
    FUZZ_CHECK(depth >= options.near - slack && depth <= options.far + slack,
               "point %ld at depth %g outside [%g, %g]", long(i), depth, options.near, options.far);
    if (options.use_workspace) {
      FUZZ_CHECK((point.array() >= options.workspace_lower.array()).all() &&
                     (point.array() <= options.workspace_upper.array()).all(),
                 "point %ld outside the workspace", long(i));
    }
    const int u = result.pixels(i, 0), w = result.pixels(i, 1);
    FUZZ_CHECK(u >= 0 && w >= 0 && u < masks[reference].width && w < masks[reference].height &&
                   masks[reference].at(u, w),
               "point %ld from pixel (%d, %d), not a mask pixel", long(i), u, w);
    const Eigen::Vector2d back = camera.projectPoint(point);
    FUZZ_CHECK((back - Eigen::Vector2d(u, w)).norm() < 1e-3 * (1 + back.norm()),
               "point %ld reprojects to (%g, %g), its pixel is (%d, %d)", long(i), back.x(),
               back.y(), u, w);
    int agreeing = 0;
    for (int v = 0; v < n_views; ++v) {
      if (v != reference) agreeing += tabgrasp::detail::insideMask(cameras[v], masks[v], point);
    }
    FUZZ_CHECK(agreeing >= required, "point %ld seen in %d masks, %d required", long(i), agreeing,
               required);
  }
  return 0;
}
