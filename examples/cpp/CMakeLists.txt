# A C++ consumer of the installed tabgrasp package:
#   cmake -S examples/cpp -B build/example -DCMAKE_PREFIX_PATH=<tabgrasp install prefix>
cmake_minimum_required(VERSION 3.18)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  project(tabgrasp_consumer LANGUAGES CXX)
endif()
if(NOT TARGET tabgrasp::tabgrasp)
  find_package(tabgrasp CONFIG REQUIRED)
endif()

add_executable(plan_and_triangulate plan_and_triangulate.cpp)
target_link_libraries(plan_and_triangulate PRIVATE tabgrasp::tabgrasp)
