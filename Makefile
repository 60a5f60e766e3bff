# One entry point for newcomers and CI. Every target installs what it needs by itself.
#   make test    - Debian headers, venv, editable install, C++ tests, C++ consumer, the build
#                  without the Debian headers (test-packaging), pytest, the fuzz corpus replay
#   make demo    - the main job: `tabgrasp run`, the robot's whole job on a few scenes (README)
#   make demo-planning - the planning benchmark on a short run, the paper's planner against ours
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

.PHONY: deps venv test test-cpp test-packaging test-python demo demo-planning bench stubs lint clean \
  test-sanitize fuzz fuzz-smoke fuzz-build fuzz-replay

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
	$(PIP) install -q --no-build-isolation -e ".[sim,vision,ml,test,cluster]" segment-anything
	touch $@

venv: $(VENV)/.installed

test: test-cpp test-packaging test-python fuzz-smoke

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

# The Python tests without those marked slow (one test over about 3.5 s here: training, the
# pull tab models' held-out renders, multi-scene and fault runs, the GL-backend subprocesses, the
# Ray cluster, the notebook); `make test` still runs everything. About 2.5 minutes here under
# load: the rest is ~450 tests of well under a second each (docs/reliability.md).
.PHONY: test-fast
test-fast: venv
	$(PY) -m pytest -q -m "not slow" tests/python

# The robot's whole job, everything perceived: calibrate, look, scan, plan, push, grasp, reseat.
DEMO_SCENES ?= 10
demo: venv
	$(VENV)/bin/tabgrasp run --scenes $(DEMO_SCENES) --seed 0 --workers $(WORKERS) --out results/run

demo-planning: venv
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

# ---- Reliability (docs/reliability.md): sanitizers and fuzzing ------------------------------
# ASan + UBSan over the GoogleTest suite (build/sanitize) and over the Python kernel tests with
# an ASan-built tabgrasp._core (build/sanitize-py). float-cast-overflow: GCC's `undefined` group
# leaves it out (clang's includes it), and float -> int casts of coordinates are a real risk here.
SANITIZE_FLAGS := -fsanitize=address,undefined,float-cast-overflow -fno-omit-frame-pointer \
  -fno-sanitize-recover=all
SAN_CXX ?= g++
SANITIZE_PY_TESTS := $(addprefix tests/python/test_,camera.py triangulation.py kdtree.py spline.py \
  raycast.py tracing.py planner.py)
SAN_SITE := $(BUILD)/sanitize-py/site
SAN_ENV := ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:strict_string_checks=1 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# The ASan runtime must come before the uninstrumented interpreter, and libstdc++ with it: ASan
# looks up the real __cxa_throw when it starts, and python does not link libstdc++ (it arrives
# later with _core), so without it the first C++ exception aborts in ASan's interceptor
# ("CHECK failed: ... real___cxa_throw ... != (0)").
SAN_PRELOAD = $$($(SAN_CXX) -print-file-name=libasan.so) $$($(SAN_CXX) -print-file-name=libstdc++.so)

test-sanitize: venv
	cmake -S . -B $(BUILD)/sanitize -G Ninja -DTABGRASP_BUILD_TESTS=ON -DCMAKE_BUILD_TYPE=Debug \
	  -DCMAKE_CXX_COMPILER=$(SAN_CXX) -DCMAKE_CXX_FLAGS="-O1 $(SANITIZE_FLAGS)" \
	  -DCMAKE_EXE_LINKER_FLAGS="$(SANITIZE_FLAGS)"
	cmake --build $(BUILD)/sanitize
	ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir $(BUILD)/sanitize --output-on-failure -j 2
	cmake -S . -B $(BUILD)/sanitize-py -G Ninja -DTABGRASP_BUILD_PYTHON=ON -DCMAKE_BUILD_TYPE=Debug \
	  -DCMAKE_CXX_COMPILER=$(SAN_CXX) -DCMAKE_CXX_FLAGS="-O1 $(SANITIZE_FLAGS)" \
	  -DCMAKE_MODULE_LINKER_FLAGS="$(SANITIZE_FLAGS)" -DPython_EXECUTABLE=$(CURDIR)/$(PY) \
	  -Dpybind11_DIR=$$($(PY) -m pybind11 --cmakedir)
	cmake --build $(BUILD)/sanitize-py
	# The package as symlinks to python/tabgrasp plus the ASan _core (the editable install's
	# finder would hand out the normal one, hence also python -S, which skips the .pth files).
	rm -rf $(SAN_SITE) && mkdir -p $(SAN_SITE) && cp -rs $(CURDIR)/python/tabgrasp $(SAN_SITE)/
	cp $(BUILD)/sanitize-py/bindings/_core*.so $(SAN_SITE)/tabgrasp/
	# detect_leaks=0: CPython (and numpy) keep interned objects and arenas alive until exit by
	# design, which LeakSanitizer reports by the thousand; the C++ suite above runs with leaks on.
	$(SAN_ENV) LD_PRELOAD="$(SAN_PRELOAD)" \
	  PYTHONPATH=$(CURDIR)/$(SAN_SITE):$$($(PY) -c "import sysconfig; print(sysconfig.get_paths()['purelib'])") \
	  $(PY) -S -c "import tabgrasp._core as c, sys; print('ASan core:', c.__file__); \
	    sys.exit('$(SAN_SITE)' not in c.__file__)"
	$(SAN_ENV) LD_PRELOAD="$(SAN_PRELOAD)" \
	  PYTHONPATH=$(CURDIR)/$(SAN_SITE):$$($(PY) -c "import sysconfig; print(sysconfig.get_paths()['purelib'])") \
	  $(PY) -S -m pytest -q -p no:cacheprovider $(SANITIZE_PY_TESTS)

# libFuzzer harnesses (tests/fuzz): clang from Debian, ASan + UBSan + the fuzzer.
FUZZ_SECONDS ?= 60
FUZZ_CXX ?= clang++-14
FUZZERS := triangulation kdtree spline raycast tracing planner
FUZZ_BUILD := $(BUILD)/fuzz

fuzz-build: deps
	@command -v $(FUZZ_CXX) >/dev/null || { echo "installing clang for the fuzzers"; \
	  $(SUDO) apt-get update -q && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -q clang-14 libclang-rt-14-dev; }
	cmake -S tests/fuzz -B $(FUZZ_BUILD) -G Ninja -DCMAKE_CXX_COMPILER=$(FUZZ_CXX)
	cmake --build $(FUZZ_BUILD)

# Each harness for FUZZ_SECONDS on a scratch corpus seeded from the committed one.
fuzz: fuzz-build
	@for f in $(FUZZERS); do mkdir -p $(FUZZ_BUILD)/corpus/$$f; \
	  echo "fuzz_$$f: $(FUZZ_SECONDS) s"; \
	  $(FUZZ_BUILD)/fuzz_$$f -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 \
	    -artifact_prefix=$(FUZZ_BUILD)/crash-$$f- $(FUZZ_BUILD)/corpus/$$f tests/fuzz/corpus/$$f \
	    2>&1 | tail -n 12 || exit 1; done

# Every committed corpus input through its harness once (files, not the folder: libFuzzer
# then mutates nothing and writes nothing): the regression gate of the fuzz findings, part of
# `make test`. About 3 s once built; the build is ~2 min on 2 cores (docs/reliability.md).
fuzz-replay: fuzz-build
	@for f in $(FUZZERS); do \
	  $(FUZZ_BUILD)/fuzz_$$f tests/fuzz/corpus/$$f/* > $(FUZZ_BUILD)/replay-$$f.log 2>&1 \
	    || { tail -n 60 $(FUZZ_BUILD)/replay-$$f.log; echo "fuzz_$$f: a corpus input fails"; exit 1; }; \
	  echo "fuzz_$$f: $$(grep -c '^Executed' $(FUZZ_BUILD)/replay-$$f.log) corpus inputs replayed"; done

# 30 s each over the committed corpus (read-only: new inputs go to a scratch directory). It
# replays the corpus first, so it fails on a regression of any finding; the fixed seed makes a
# slower machine explore a prefix of the same inputs, and the run cap keeps a faster one
# within the executions checked clean here at that seed (120 s each; docs/decisions/0026).
fuzz-smoke: fuzz-build
	@for f in $(FUZZERS); do rm -rf $(FUZZ_BUILD)/smoke/$$f; mkdir -p $(FUZZ_BUILD)/smoke/$$f; \
	  case $$f in triangulation) runs=48000;; kdtree) runs=490000;; spline) runs=170000;; \
	    raycast) runs=24000;; tracing) runs=9000;; planner) runs=290;; *) runs=-1;; esac; \
	  echo "fuzz_$$f: 30 s, at most $$runs runs"; \
	  $(FUZZ_BUILD)/fuzz_$$f -seed=1 -max_total_time=30 -runs=$$runs -print_final_stats=1 \
	    -artifact_prefix=$(FUZZ_BUILD)/crash-$$f- $(FUZZ_BUILD)/smoke/$$f tests/fuzz/corpus/$$f \
	    > $(FUZZ_BUILD)/smoke-$$f.log 2>&1 || { tail -n 60 $(FUZZ_BUILD)/smoke-$$f.log; exit 1; }; \
	  grep -E "stat::number_of_executed_units|Done" $(FUZZ_BUILD)/smoke-$$f.log | tr '\n' ' '; echo; done

clean:
	rm -rf $(BUILD) $(VENV) results
