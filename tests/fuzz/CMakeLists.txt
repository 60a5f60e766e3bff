# libFuzzer harnesses over the C++ entry points (docs/reliability.md). clang only:
#   cmake -S tests/fuzz -B build/fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++-14
cmake_minimum_required(VERSION 3.18)
project(tabgrasp_fuzz LANGUAGES CXX)

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzzers need clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
endif()
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# The library target, with its Eigen and nanoflann look-ups, from the repository root.
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../.. tabgrasp EXCLUDE_FROM_ALL)

# -O1 -UNDEBUG: fast enough to fuzz, with Eigen's own bounds assertions on.
set(TABGRASP_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer)
foreach(name triangulation kdtree spline raycast tracing planner)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE tabgrasp::tabgrasp)
  target_compile_options(fuzz_${name} PRIVATE ${TABGRASP_FUZZ_FLAGS} -O1 -g -UNDEBUG -Wall -Wextra)
  target_link_options(fuzz_${name} PRIVATE ${TABGRASP_FUZZ_FLAGS})
endforeach()
