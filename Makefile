# Two commands set everything up on a fresh machine (Python 3.11, a C++17 compiler, CMake >= 3.18):
#   make reproduce   -> installs everything, runs the full reproduction (the main job)
#   make test        -> installs everything, runs the test suite
#   make docs        -> the API reference from the docstrings (pdoc) into docs/api/ (not committed)
# The install uses the exact tested versions (constraints.txt); pyproject.toml only gives ranges.
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= results

.PHONY: reproduce test setup system-deps benchmarks docs clean core-dev

$(STAMP): pyproject.toml constraints.txt CMakeLists.txt $(shell find cpp -type f 2>/dev/null)
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON) on PATH"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# the compiled core's build tools and the wheels it builds against, then the package itself
	# built against exactly those (no isolated build env: the core links the venv's libraries)
	$(BIN)/python -m pip install --quiet -c constraints.txt scikit-build-core nanobind cmeel-eigen pin mujoco
	$(BIN)/python -m pip install --quiet -c constraints.txt --no-build-isolation -e ".[test]"
	touch $(STAMP)

# Offscreen OpenGL for MuJoCo's renderer (snapshots, video): Debian's OSMesa.
system-deps:
	@if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then \
	  if command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null) \
	      || echo "warning: could not install libosmesa6; pictures will be skipped with a message"; \
	  else echo "note: libosmesa6 missing and apt-get unavailable; pictures will be skipped with a message"; fi; \
	fi

setup: $(STAMP) system-deps

reproduce: setup
	MUJOCO_GL=osmesa $(BIN)/dqadmittance reproduce --out $(OUT)

test: setup
	MUJOCO_GL=osmesa $(BIN)/python -m pytest -q

benchmarks: setup
	$(BIN)/python benchmarks/run_all.py

# API reference (HTML) of the public modules; any pdoc warning (broken cross-reference,
# unparsable docstring) fails the build (tests/test_docs_build.py runs the same function)
docs: $(STAMP)
	$(BIN)/python -m dqadmittance._docs --out docs/api

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis

# Developer build of the compiled core into src/dqadmittance/ (for PYTHONPATH=src work in a
# checkout without an editable install); `make setup` builds it for the venv by itself.
core-dev:
	cmake -S . -B build/dev -G Ninja -DPython_EXECUTABLE=$(abspath $(BIN)/python) >/dev/null
	cmake --build build/dev
	cp build/dev/_core*.so src/dqadmittance/
