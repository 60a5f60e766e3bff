cmake_minimum_required(VERSION 3.18)
project(tabgrasp VERSION 0.1.0 LANGUAGES CXX)

option(TABGRASP_BUILD_TESTS "Build the GoogleTest suite" OFF)
option(TABGRASP_BUILD_BENCHMARKS "Build the Google Benchmark kernels" OFF)
option(TABGRASP_BUILD_PYTHON "Build the tabgrasp._core Python module" OFF)
option(TABGRASP_BUILD_EXAMPLES "Build the C++ examples" OFF)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
# Eigen3::Eigen and tabgrasp_nanoflann: the system's, else cmeel-eigen / the vendored header.
include(TabgraspDependencies)
find_package(Threads REQUIRED)  # raycast.hpp splits its rays over std::thread

# The library itself is header-only: an INTERFACE target that carries its include path,
# the C++ standard and its two dependencies to whoever links it.
add_library(tabgrasp INTERFACE)
add_library(tabgrasp::tabgrasp ALIAS tabgrasp)
target_include_directories(tabgrasp INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(tabgrasp INTERFACE cxx_std_17)
target_link_libraries(tabgrasp INTERFACE Eigen3::Eigen tabgrasp_nanoflann Threads::Threads)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(TABGRASP_BUILD_PYTHON)
  # The Python build installs only the extension module; the headers ship with the C++ install.
  add_subdirectory(bindings)
else()
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  if(TABGRASP_VENDORED_NANOFLANN_USED)
    install(FILES third_party/nanoflann/include/nanoflann.hpp third_party/nanoflann/COPYING
            DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tabgrasp/third_party/nanoflann)
  endif()
  install(TARGETS tabgrasp tabgrasp_nanoflann EXPORT tabgraspTargets)
  install(EXPORT tabgraspTargets NAMESPACE tabgrasp::
          DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/tabgrasp)
  configure_package_config_file(cmake/tabgraspConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/tabgraspConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/tabgrasp)
  # The library has no binary, so any architecture may consume it.
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/tabgraspConfigVersion.cmake
    COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tabgraspConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/tabgraspConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/tabgrasp)
endif()

if(TABGRASP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
if(TABGRASP_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(TABGRASP_BUILD_EXAMPLES)
  add_subdirectory(examples/cpp)
endif()
