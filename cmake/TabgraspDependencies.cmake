# Eigen and nanoflann: the system's headers when present (Debian: libeigen3-dev,
# libnanoflann-dev), else packaged fallbacks, else one clear error at configure time.
#
#   Eigen      system Eigen3Config.cmake, else the `cmeel-eigen` wheel (PyPI) found through the
#              Python interpreter's import path (pip's isolated build installs it: pyproject's
#              build-system.requires), else FATAL_ERROR naming what to install.
#   nanoflann  system nanoflannConfig.cmake, else the release header vendored in
#              third_party/nanoflann (BSD, see its COPYING), unless
#              TABGRASP_VENDORED_NANOFLANN=OFF, then FATAL_ERROR naming what to install.
#
# TABGRASP_IGNORE_SYSTEM_DEPS=ON hides /usr and /usr/local from these two look-ups only (the
# packaging check in tests/packaging uses it to prove the fallbacks on a Debian machine).
#
# Defines: the targets Eigen3::Eigen and tabgrasp_nanoflann (an INTERFACE target that links
# nanoflann::nanoflann or carries the vendored include path), and
#   TABGRASP_EIGEN_SOURCE, TABGRASP_NANOFLANN_SOURCE   "system" / "cmeel-eigen" / "vendored"
#   TABGRASP_VENDORED_NANOFLANN_USED                   ON when the vendored header is used

option(TABGRASP_IGNORE_SYSTEM_DEPS
  "Ignore Eigen and nanoflann under /usr and /usr/local (tests the fallbacks)" OFF)
option(TABGRASP_VENDORED_NANOFLANN
  "Use third_party/nanoflann when no system nanoflann is found" ON)
option(TABGRASP_CMEEL_EIGEN "Use the cmeel-eigen wheel when no system Eigen is found" ON)

set(_tabgrasp_saved_ignore_prefix "${CMAKE_IGNORE_PREFIX_PATH}")
set(_tabgrasp_saved_ignore_path "${CMAKE_IGNORE_PATH}")
if(TABGRASP_IGNORE_SYSTEM_DEPS)
  # CMAKE_IGNORE_PREFIX_PATH needs CMake 3.23; the directories below cover older ones too.
  list(APPEND CMAKE_IGNORE_PREFIX_PATH /usr /usr/local)
  foreach(_prefix /usr /usr/local)
    list(APPEND CMAKE_IGNORE_PATH ${_prefix}/share/eigen3/cmake ${_prefix}/share/nanoflann/cmake
         ${_prefix}/lib/cmake/eigen3 ${_prefix}/lib/cmake/nanoflann
         ${_prefix}/share/cmake/nanoflann ${_prefix}/include/eigen3)
  endforeach()
  set(Eigen3_DIR "Eigen3_DIR-NOTFOUND" CACHE PATH "" FORCE)
  set(nanoflann_DIR "nanoflann_DIR-NOTFOUND" CACHE PATH "" FORCE)
endif()

# --- Eigen -------------------------------------------------------------------------------
set(TABGRASP_EIGEN_SOURCE "")
find_package(Eigen3 3.3 QUIET NO_MODULE)
if(Eigen3_FOUND)
  set(TABGRASP_EIGEN_SOURCE "system")
elseif(TABGRASP_CMEEL_EIGEN)
  # The cmeel-eigen wheel installs <site-packages>/cmeel.prefix/share/eigen3/cmake. Ask the
  # interpreter the build uses (scikit-build-core passes Python_EXECUTABLE) where its
  # site-packages are, so an isolated pip build finds the wheel its requirements installed.
  set(_tabgrasp_python "${Python_EXECUTABLE}")
  if(NOT _tabgrasp_python)
    find_program(_tabgrasp_python NAMES python3 python)
  endif()
  set(_tabgrasp_cmeel_hints "")
  if(_tabgrasp_python)
    execute_process(
      COMMAND "${_tabgrasp_python}" -c
        "import os, sys, sysconfig; paths = list(sys.path) + [sysconfig.get_paths()[k] for k in ('purelib', 'platlib')]; print(';'.join(os.path.join(p, 'cmeel.prefix') for p in paths if p and os.path.isdir(os.path.join(p, 'cmeel.prefix'))))"
      OUTPUT_VARIABLE _tabgrasp_cmeel_hints OUTPUT_STRIP_TRAILING_WHITESPACE
      RESULT_VARIABLE _tabgrasp_python_rc ERROR_QUIET)
  endif()
  foreach(_prefix ${CMAKE_PREFIX_PATH})
    if(IS_DIRECTORY "${_prefix}/cmeel.prefix")
      list(APPEND _tabgrasp_cmeel_hints "${_prefix}/cmeel.prefix")
    endif()
  endforeach()
  if(_tabgrasp_cmeel_hints)
    find_package(Eigen3 3.3 QUIET NO_MODULE NO_DEFAULT_PATH PATHS ${_tabgrasp_cmeel_hints}
                 PATH_SUFFIXES share/eigen3/cmake lib/cmake/eigen3)
    if(Eigen3_FOUND)
      set(TABGRASP_EIGEN_SOURCE "cmeel-eigen")
    endif()
  endif()
endif()
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR
    "tabgrasp: Eigen 3.3+ not found. Install one of:\n"
    "  Debian/Ubuntu:  apt-get install libeigen3-dev\n"
    "  PyPI:           pip install cmeel-eigen   (into the Python that builds tabgrasp; "
    "`pip install .` with build isolation installs it by itself)\n"
    "  elsewhere:      pass -DEigen3_DIR=<dir with Eigen3Config.cmake>")
endif()

# --- nanoflann ---------------------------------------------------------------------------
set(TABGRASP_NANOFLANN_SOURCE "")
set(TABGRASP_VENDORED_NANOFLANN_USED OFF)
find_package(nanoflann QUIET)
if(nanoflann_FOUND AND TARGET nanoflann::nanoflann)
  set(TABGRASP_NANOFLANN_SOURCE "system")
elseif(TABGRASP_VENDORED_NANOFLANN AND EXISTS "${PROJECT_SOURCE_DIR}/third_party/nanoflann/include/nanoflann.hpp")
  set(TABGRASP_NANOFLANN_SOURCE "vendored")
  set(TABGRASP_VENDORED_NANOFLANN_USED ON)
else()
  message(FATAL_ERROR
    "tabgrasp: nanoflann not found. Install one of:\n"
    "  Debian/Ubuntu:  apt-get install libnanoflann-dev\n"
    "  or configure with -DTABGRASP_VENDORED_NANOFLANN=ON (the default) from a source tree "
    "that has third_party/nanoflann/include/nanoflann.hpp\n"
    "  elsewhere:      pass -Dnanoflann_DIR=<dir with nanoflannConfig.cmake>")
endif()

add_library(tabgrasp_nanoflann INTERFACE)
if(TABGRASP_VENDORED_NANOFLANN_USED)
  # Installed next to tabgrasp's own headers (include/tabgrasp/third_party/nanoflann) so that
  # an installed tabgrasp needs no system nanoflann either. As a -I/-isystem path it comes
  # before the compiler's own /usr/include, so a stray system nanoflann.hpp is not picked.
  target_include_directories(tabgrasp_nanoflann SYSTEM INTERFACE
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/third_party/nanoflann/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/tabgrasp/third_party/nanoflann>)
else()
  target_link_libraries(tabgrasp_nanoflann INTERFACE nanoflann::nanoflann)
endif()

set(CMAKE_IGNORE_PREFIX_PATH "${_tabgrasp_saved_ignore_prefix}")
set(CMAKE_IGNORE_PATH "${_tabgrasp_saved_ignore_path}")
message(STATUS "tabgrasp: Eigen ${Eigen3_VERSION} (${TABGRASP_EIGEN_SOURCE}), "
               "nanoflann (${TABGRASP_NANOFLANN_SOURCE})")
