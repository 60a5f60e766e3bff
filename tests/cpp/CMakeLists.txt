find_package(GTest REQUIRED)

add_executable(tabgrasp_tests
  test_camera.cpp
  test_triangulation.cpp
  test_kdtree.cpp
  test_spline.cpp
  test_planner.cpp
  test_recipe.cpp
  test_raycast.cpp
  test_tracing.cpp
  test_regressions.cpp)
target_link_libraries(tabgrasp_tests PRIVATE tabgrasp::tabgrasp GTest::gtest GTest::gtest_main)
target_compile_options(tabgrasp_tests PRIVATE -Wall -Wextra)
include(GoogleTest)
gtest_discover_tests(tabgrasp_tests)

# Replays planning cases from a file (tests/python/test_recipe_cpp.py drives it).
add_executable(tabgrasp_recipe_replay recipe_replay.cpp)
target_link_libraries(tabgrasp_recipe_replay PRIVATE tabgrasp::tabgrasp)
target_compile_options(tabgrasp_recipe_replay PRIVATE -Wall -Wextra)
