# One entry point for newcomers and CI. Every target installs what it needs by itself.
#   make test    - Debian headers, venv, editable install, C++ tests, C++ consumer, the build
#                  without the Debian headers (test-packaging), pytest
#   make demo    - the main job: the planning benchmark on a short run (see README)
#   make bench   - the kernel benchmarks (Google Benchmark + the Python comparison)
#   make stubs   - regenerate python/tabgrasp/_core.pyi from the compiled module (after binding changes)
#   make lint    - ruff, clang-format and the import layers (import-linter, pyproject.toml)

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
BUILD := build
# pybind11-stubgen writes _core.pyi; pinned so that `make stubs` gives the same text everywhere.
STUBGEN := pybind11-stubgen==3.0.0
# Mesa's EGL (llvmpipe) and OSMesa: MuJoCo's offscreen renders on a machine without a GPU.
DEBIAN_PACKAGES := libeigen3-dev libnanoflann-dev libgtest-dev libbenchmark-dev cmake ninja-build g++ \
  libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# The learned models (segmenters, key points) need torch; these releases lie on this machine
# kind's disk (pyproject keeps a plain range for users elsewhere, who get CPU builds).
TORCH ?= torch==2.14.1 torchvision==0.29.1
SCENES ?= 50
WORKERS ?= 2

.PHONY: deps venv test test-cpp test-packaging test-python demo bench stubs lint clean

deps:
	@missing=""; for p in $(DEBIAN_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	$(PYTHON) -c "import ensurepip" 2>/dev/null || missing="$$missing python3-venv"; \
	if [ -n "$$missing" ]; then echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -q && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -q $$missing; fi

# The editable install does not rebuild on import: any header or binding change reinstalls.
$(VENV)/.installed: pyproject.toml CMakeLists.txt $(wildcard bindings/* include/tabgrasp/*.hpp) | deps
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q "scikit-build-core>=0.10" "pybind11>=2.12"
	$(PIP) install -q $(TORCH)
	$(PIP) install -q --no-build-isolation -e ".[sim,vision,ml,test]" segment-anything
	touch $@

venv: $(VENV)/.installed

test: test-cpp test-packaging test-python

test-cpp: deps
	cmake -S . -B $(BUILD)/cpp -G Ninja -DTABGRASP_BUILD_TESTS=ON -DTABGRASP_BUILD_BENCHMARKS=ON
	cmake --build $(BUILD)/cpp
	ctest --test-dir $(BUILD)/cpp --output-on-failure
	cmake --install $(BUILD)/cpp --prefix $(BUILD)/prefix
	cmake -S examples/cpp -B $(BUILD)/example -G Ninja -DCMAKE_PREFIX_PATH=$(CURDIR)/$(BUILD)/prefix
	cmake --build $(BUILD)/example
	$(BUILD)/example/plan_and_triangulate

# Without the Debian headers: cmeel-eigen + the vendored nanoflann 1.5.5 (its own venv under
# build/packaging), the kd-tree tests on nanoflann 1.5+, and the configure errors. ~1 min.
test-packaging: deps
	PYTHON=$(PYTHON) tests/packaging/check_deps_fallback.sh

test-python: venv
	$(PY) -m pytest -q tests/python

demo: venv
	$(VENV)/bin/tabgrasp bench planning --scenes $(SCENES) --seed 0 --planner paper --planner tabgrasp \
	  --workers $(WORKERS) --out results/planning

bench: venv test-cpp
	$(BUILD)/cpp/benchmarks/tabgrasp_kernels --benchmark_min_time=0.2
	$(PY) benchmarks/bench_kernels.py --out results/kernels

# The stub of the compiled module; tests/python/test_core_stubs.py says when to rerun this.
stubs: venv
	$(PIP) install -q "$(STUBGEN)"
	rm -rf $(BUILD)/stubs
	$(PY) -m pybind11_stubgen tabgrasp._core -o $(BUILD)/stubs --numpy-array-wrap-with-annotated --exit-code
	cp $(BUILD)/stubs/tabgrasp/_core.pyi python/tabgrasp/_core.pyi

lint: venv
	$(VENV)/bin/ruff check python tests benchmarks examples
	$(VENV)/bin/lint-imports --no-cache
	clang-format --dry-run --Werror include/tabgrasp/*.hpp bindings/*.cpp bindings/*.hpp tests/cpp/*.cpp

clean:
	rm -rf $(BUILD) $(VENV) results
