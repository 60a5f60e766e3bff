#include <optional>

#include "bindings.hpp"
#include "tabgrasp/raycast.hpp"

namespace tabgrasp::bindings {

void bind_raycast(py::module_& module) {
  using Mask = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;
  module.def(
      "reconstruct_local",
      [](const std::vector<PinholeCamera<double>>& cameras, const std::vector<Mask>& masks,
         int reference, double near, double far, double step, int min_views,
         std::optional<Vector3<double>> workspace_lower,
         std::optional<Vector3<double>> workspace_upper, std::int64_t max_samples, int threads,
         const std::vector<Mask>& colour_images, double colour_tolerance, int min_colour_views) {
        std::vector<MaskView> views;
        for (const Mask& mask : masks) {
          if (mask.ndim() != 2) throw std::invalid_argument("masks must be 2-D (H, W) arrays");
          views.push_back(
              {mask.data(), static_cast<int>(mask.shape(1)), static_cast<int>(mask.shape(0))});
        }
        std::vector<ColourView> colours;
        for (const Mask& image : colour_images) {
          if (image.ndim() != 3 || image.shape(2) != 3)
            throw std::invalid_argument("colour images must be (H, W, 3) uint8 arrays");
          colours.push_back(
              {image.data(), static_cast<int>(image.shape(1)), static_cast<int>(image.shape(0))});
        }
        RaycastOptions<double> options;
        options.colour_tolerance = colour_tolerance;
        options.min_colour_views = min_colour_views;
        options.near = near;
        options.far = far;
        options.step = step;
        options.min_views = min_views;
        options.max_samples = max_samples;
        options.threads = threads;
        if (workspace_lower && workspace_upper) {
          options.use_workspace = true;
          options.workspace_lower = *workspace_lower;
          options.workspace_upper = *workspace_upper;
        }
        RaycastResult<double> result;
        {
          py::gil_scoped_release release;  // the masks stay referenced by the argument list
          result = reconstructLocal(cameras, views, reference, options, colours);
        }
        return py::make_tuple(result.points, result.pixels, result.samples_tested,
                              result.budget_exhausted);
      },
      py::arg("cameras"), py::arg("masks"), py::arg("reference"), py::arg("near"), py::arg("far"),
      py::arg("step"), py::arg("min_views"), py::arg("workspace_lower"), py::arg("workspace_upper"),
      py::arg("max_samples"), py::arg("threads"), py::arg("colour_images"),
      py::arg("colour_tolerance"), py::arg("min_colour_views"),
      "Ray-cast the reference mask: (points (N, 3), pixels (N, 2), samples tested, budget hit).");
}

}  // namespace tabgrasp::bindings
