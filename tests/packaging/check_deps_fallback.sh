#!/usr/bin/env bash
# tabgrasp without the Debian headers (libeigen3-dev, libnanoflann-dev): proves that the
# build falls back to the cmeel-eigen wheel and the vendored nanoflann 1.5.5
# (cmake/TabgraspDependencies.cmake), and that without fallbacks configure stops with one
# message naming what to install. Run by `make test-packaging` (part of `make test`).
#
# As root where `unshare -m` works (CI), the system headers are really hidden: a private
# mount namespace mounts empty directories over /usr/{include,share}/eigen3 and
# /usr/share/nanoflann, and a header that is only an #error over /usr/include/nanoflann.hpp.
# Elsewhere the configure runs get -DTABGRASP_IGNORE_SYSTEM_DEPS=ON instead.
#
#   tests/packaging/check_deps_fallback.sh          # ~1-2 min: configure, kd-tree tests, errors
#   tests/packaging/check_deps_fallback.sh --full   # also `pip wheel .` (isolated) + import, ~10 min
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
OUT="${TABGRASP_PACKAGING_BUILD:-$ROOT/build/packaging}"
PYTHON="${PYTHON:-python3}"
FULL=0
[ "${1:-}" = "--full" ] && FULL=1
GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)
VENV="$OUT/venv"
VPY="$VENV/bin/python"

step() { echo "== deps-fallback: $*"; }
fail() { echo "FAIL deps-fallback: $*" >&2; exit 1; }

# The fallback's packages, in a venv of its own (the one `pip install .` would get).
if [ -z "${TABGRASP_HIDDEN:-}" ]; then
  mkdir -p "$OUT"
  if [ ! -f "$VENV/.ready" ]; then
    step "venv with cmeel-eigen and pybind11 ($VENV)"
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV"
    "$VPY" -m pip install -q --disable-pip-version-check cmeel-eigen "pybind11>=2.12"
    touch "$VENV/.ready"
  fi
  if [ "$(id -u)" = 0 ] && unshare -m --propagation private true 2>/dev/null; then
    exec env TABGRASP_HIDDEN=1 unshare -m --propagation private bash "${BASH_SOURCE[0]}" "$@"
  fi
  TABGRASP_HIDDEN=0
fi

HIDE=()
if [ "$TABGRASP_HIDDEN" = 1 ]; then
  mkdir -p "$OUT/hidden/empty"
  printf '#error "system nanoflann.hpp hidden by tests/packaging/check_deps_fallback.sh"\n' \
    >"$OUT/hidden/nanoflann.hpp"
  for prefix in /usr /usr/local; do
    for dir in "$prefix/include/eigen3" "$prefix/share/eigen3" "$prefix/share/nanoflann" \
               "$prefix/lib/cmake/eigen3" "$prefix/lib/cmake/nanoflann"; do
      [ -d "$dir" ] && mount --bind "$OUT/hidden/empty" "$dir"
    done
    [ -f "$prefix/include/nanoflann.hpp" ] && mount --bind "$OUT/hidden/nanoflann.hpp" "$prefix/include/nanoflann.hpp"
  done
  [ -z "$(ls -A /usr/include/eigen3 2>/dev/null)" ] || fail "could not hide /usr/include/eigen3"
  step "system Eigen and nanoflann hidden (private mount namespace)"
else
  HIDE=(-DTABGRASP_IGNORE_SYSTEM_DEPS=ON)
  step "no mount namespace here: CMake told to ignore /usr, /usr/local (TABGRASP_IGNORE_SYSTEM_DEPS)"
fi

# 1. The kd-tree tests against the fallbacks: Eigen from cmeel-eigen, nanoflann 1.5.5 vendored
#    (so kdtree.hpp's nanoflann >= 1.5 branch is compiled and run).
step "configure + build + run tests/cpp/test_kdtree.cpp on the fallbacks"
rm -rf "$OUT/kdtree"
cmake -S "$ROOT/tests/packaging/deps_fallback" -B "$OUT/kdtree" "${GEN[@]}" "${HIDE[@]}" \
  -DPython_EXECUTABLE="$VPY" -DCMAKE_BUILD_TYPE=Release >"$OUT/kdtree.log" 2>&1 \
  || { cat "$OUT/kdtree.log"; fail "configure on the fallbacks failed"; }
grep -E "tabgrasp: Eigen [0-9.]+ \(cmeel-eigen\), nanoflann \(vendored\)" "$OUT/kdtree.log" \
  || { cat "$OUT/kdtree.log"; fail "configure did not pick cmeel-eigen and the vendored nanoflann"; }
cmake --build "$OUT/kdtree" || fail "kd-tree tests do not compile on the fallbacks"
"$OUT/kdtree/kdtree_deps_check" || fail "kd-tree tests fail on the fallbacks"

# 2. The Python module's configure, as scikit-build-core runs it, and the binding that uses
#    both dependencies compiled.
step "configure the Python build (TABGRASP_BUILD_PYTHON=ON) and compile bind_kdtree.cpp"
rm -rf "$OUT/python"
cmake -S "$ROOT" -B "$OUT/python" "${GEN[@]}" "${HIDE[@]}" -DTABGRASP_BUILD_PYTHON=ON \
  -DPython_EXECUTABLE="$VPY" -Dpybind11_DIR="$("$VPY" -m pybind11 --cmakedir)" \
  >"$OUT/python.log" 2>&1 || { cat "$OUT/python.log"; fail "Python-build configure failed"; }
grep -E "\(cmeel-eigen\), nanoflann \(vendored\)" "$OUT/python.log" >/dev/null \
  || { cat "$OUT/python.log"; fail "Python build did not pick the fallbacks"; }
cmake --build "$OUT/python" --target bindings/CMakeFiles/_core.dir/bind_kdtree.cpp.o 2>/dev/null \
  || cmake --build "$OUT/python" --target _core \
  || fail "bind_kdtree.cpp does not compile on the fallbacks"

# 3. Without fallbacks: configure stops with one message naming what to install.
step "configure without fallbacks stops with the install hint"
expect_error() {  # name, pattern..., -- cmake args...
  local name="$1"; shift
  local patterns=()
  while [ "$1" != "--" ]; do patterns+=("$1"); shift; done
  shift
  rm -rf "$OUT/$name"
  if cmake -S "$ROOT" -B "$OUT/$name" "${GEN[@]}" "${HIDE[@]}" "$@" >"$OUT/$name.log" 2>&1; then
    cat "$OUT/$name.log"; fail "$name: configure succeeded without the dependency"
  fi
  for pattern in "${patterns[@]}"; do
    grep -F -- "$pattern" "$OUT/$name.log" >/dev/null \
      || { cat "$OUT/$name.log"; fail "$name: message lacks '$pattern'"; }
  done
  echo "   $name: $(grep -m1 -F 'not found' "$OUT/$name.log" | sed 's/^ *//')"
}
expect_error no-eigen "Eigen 3.3+ not found" "apt-get install libeigen3-dev" "pip install cmeel-eigen" \
  -- -DPython_EXECUTABLE="$VPY" -DTABGRASP_CMEEL_EIGEN=OFF
expect_error no-nanoflann "nanoflann not found" "apt-get install libnanoflann-dev" \
  -- -DPython_EXECUTABLE="$VPY" -DTABGRASP_VENDORED_NANOFLANN=OFF

# 4. (--full) The real thing, as a user off Debian runs it: an isolated `pip wheel .` from a
#    bare venv (the build's own environment gets scikit-build-core, pybind11 and cmeel-eigen
#    from PyPI), the wheel installed there and imported. Compiles the whole module: minutes.
if [ "$FULL" = 1 ]; then
  step "pip wheel . from a bare venv (build isolation)"
  rm -rf "$OUT/bare" "$OUT/wheel" "$OUT/wheel-build"
  "$PYTHON" -m venv "$OUT/bare"
  "$OUT/bare/bin/pip" wheel -v --no-deps "$ROOT" -w "$OUT/wheel" -Cbuild-dir="$OUT/wheel-build" \
    >"$OUT/wheel.log" 2>&1 || { tail -50 "$OUT/wheel.log"; fail "pip wheel . failed without the system headers"; }
  grep -E "tabgrasp: Eigen [0-9.]+ \(cmeel-eigen\), nanoflann \(vendored\)" "$OUT/wheel.log" \
    || { tail -50 "$OUT/wheel.log"; fail "the isolated build did not use cmeel-eigen and the vendored nanoflann"; }
  "$OUT/bare/bin/pip" install -q "$OUT"/wheel/tabgrasp-*.whl
  (cd "$OUT" && "$OUT/bare/bin/python" -c "
import numpy as np
from tabgrasp import _core
tree = _core.KDTree(np.random.default_rng(0).random((100, 3)))
offsets, indices, _ = tree.radius(np.zeros((1, 3)), 0.5)
print('tabgrasp._core from', _core.__file__, '- radius query:', len(indices), 'neighbours')
") || fail "the wheel built without the system headers does not import"
fi
echo "deps-fallback: all checks passed"
