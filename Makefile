# Sketch Transfer — the commands a user and CI run. See README.md.
#   make          build the C core, the C tests and the Python module (addon/sketch_transfer/_sat.abi3.so)
#   make test     every test suite: C tests (CTest), Python/CLI tests, Blender headless tests
#   make test-c, test-python, test-blender, test-farm: one suite; each builds first (incremental, a few
#                 seconds when nothing changed), so it works on a fresh clone and tests the current sources
#   make demo     the main job on the embedded default
BUILD ?= build
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
PYTHON ?= /usr/bin/python3
BLENDER ?= blender
CMAKE_FLAGS ?=

.PHONY: all build deps test test-c test-python test-blender test-farm test-matrix package demo fuzz sanitize valgrind clean quality

all: build

deps:
	@scripts/ensure-deps.sh build

build: deps
	@cmake -S . -B $(BUILD) -DPython3_EXECUTABLE=$(PYTHON) $(CMAKE_FLAGS) >/dev/null
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@scripts/ensure-deps.sh test
	@$(MAKE) --no-print-directory test-c test-python test-blender test-farm

# Each suite depends on build: the C tests live in $(BUILD), the others load the module that build writes
# (addon/sketch_transfer/_sat.abi3.so). scripts/sanitize.sh and valgrind.sh build and run their own copies.
test-c: build
	@cd $(BUILD) && ctest --output-on-failure

test-python: build
	@PYTHONPATH=addon $(PYTHON) -m unittest discover -s addon/sketch_transfer/tests -t addon -v

# The farm: Slurm on a loopback cluster (root; installs Debian's Slurm and munge), the Flamenco job type under Node.
test-farm: build
	@PYTHONPATH=addon $(PYTHON) -m unittest discover -s farm/tests -t . -v

test-blender: build
	@BLENDER=$(BLENDER) $(PYTHON) blender_tests/run.py

demo: build
	@scripts/ensure-deps.sh demo
	@$(BLENDER) -b --factory-startup --python-exit-code 1 --python demo/run_demo.py -- --out out/demo

# dist/: add-on zip (Blender 3.4-4.1) and extension (4.2+, built and validated in the trixie chroot when available)
package: build
	@$(PYTHON) scripts/package.py

# Transfer quality (docs/quality.md): every case of bench/quality_cases.py under the named option sets; needs
# ../shared/data and Blender (the remesh case). QUALITY_ARGS passes more, e.g. QUALITY_ARGS="--cases remesh".
QUALITY_ARGS ?= --sets default mvc old-default --json $(BUILD)/quality/quality.json
quality: build
	@PYTHONPATH=addon nice $(PYTHON) bench/quality.py $(QUALITY_ARGS)

# Reliability (docs/reliability.md): libFuzzer harnesses (FUZZ_SECONDS per harness, default 600), the C and Python
# tests under ASan+UBSan, and the C tests under valgrind.
fuzz:
	@scripts/fuzz.sh

sanitize:
	@PYTHON=$(PYTHON) scripts/sanitize.sh

valgrind:
	@scripts/valgrind.sh

clean:
	rm -rf $(BUILD) dist addon/sketch_transfer/_sat.abi3.so

# Blender 3.4 (this machine), 4.3 (Debian 13 chroot) and 5.2 (Debian sid chroot); chroots are cached.
test-matrix: build
	@scripts/test-matrix.sh
