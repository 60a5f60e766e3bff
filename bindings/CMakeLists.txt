find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_core MODULE
  module.cpp
  bind_camera.cpp
  bind_triangulation.cpp
  bind_kdtree.cpp
  bind_spline.cpp
  bind_planner.cpp
  bind_raycast.cpp
  bind_tracing.cpp)
target_link_libraries(_core PRIVATE tabgrasp::tabgrasp)
install(TARGETS _core LIBRARY DESTINATION tabgrasp)
