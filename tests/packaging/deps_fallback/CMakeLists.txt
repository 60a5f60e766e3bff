# The kd-tree tests built against whatever tabgrasp's dependency look-up picked (see
# cmake/TabgraspDependencies.cmake); check_deps_fallback.sh runs it with the system headers
# hidden, so that is cmeel-eigen and the vendored nanoflann 1.5.5.
cmake_minimum_required(VERSION 3.18)
project(tabgrasp_deps_fallback LANGUAGES CXX)

get_filename_component(TABGRASP_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../../.. ABSOLUTE)
add_subdirectory(${TABGRASP_ROOT} tabgrasp)

set(TABGRASP_EXPECT_NANOFLANN_MIN "0x150" CACHE STRING "Smallest NANOFLANN_VERSION accepted")
find_package(GTest REQUIRED)
add_executable(kdtree_deps_check ${TABGRASP_ROOT}/tests/cpp/test_kdtree.cpp nanoflann_version_check.cpp)
target_include_directories(kdtree_deps_check PRIVATE ${TABGRASP_ROOT}/tests/cpp)
target_compile_definitions(kdtree_deps_check PRIVATE
  TABGRASP_EXPECT_NANOFLANN_MIN=${TABGRASP_EXPECT_NANOFLANN_MIN})
target_link_libraries(kdtree_deps_check PRIVATE tabgrasp::tabgrasp GTest::gtest GTest::gtest_main)
target_compile_options(kdtree_deps_check PRIVATE -Wall -Wextra)
