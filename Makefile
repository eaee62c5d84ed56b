# Two entry points: `make demo` (the end-to-end demo on generated data) and `make test`.
# Each creates .venv when it is missing and installs the package into it. Needs Python >= 3.10
# with venv; `make test` also needs cmake and a C compiler, and installs gcc-arm-none-eabi and
# qemu-system-arm with apt-get when they are missing and make runs as root (otherwise it stops
# and says what to install).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.poseaug-installed
EXTRAS ?= all

.PHONY: demo test test-python venv clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null || { \
	    echo "make: $(PYTHON) is missing or older than Python 3.10: install Python >= 3.10 or run make PYTHON=python3.X" >&2; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || { rm -rf $(VENV); \
	    echo "make: $(PYTHON) -m venv failed: on Debian/Ubuntu install python3-venv (as root: apt-get install -y python3-venv)" >&2; exit 1; }
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[$(EXTRAS)]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/poseaug demo --out demo_out

test: test-firmware test-python

# Device library: host build + ctest (unit tests, golden vectors), the firmware image for the
# emulated Cortex-M3 (firmware_protocol/qemu, the qemu_device target: its motion table is made
# with the venv's Python), then the Cortex-M cross build with the heap/float symbol check and
# the code size. gcc-arm-none-eabi and qemu-system-arm: see ensure_toolchain.sh; the pytest
# run of test-python boots the image in QEMU (tests/firmware/test_qemu_device.py).
FW_C := firmware_protocol/c
FW_BUILD := $(FW_C)/build
.PHONY: test-firmware
test-firmware: $(STAMP)
	@command -v cmake >/dev/null 2>&1 || { \
	    echo "make: cmake is missing: install it (Debian/Ubuntu, as root: apt-get install -y cmake)" >&2; exit 1; }
	@command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || command -v clang >/dev/null 2>&1 || { \
	    echo "make: no C compiler (cc, gcc or clang): install one (Debian/Ubuntu, as root: apt-get install -y gcc)" >&2; exit 1; }
	sh $(FW_C)/arm/ensure_toolchain.sh arm-none-eabi-gcc qemu-system-arm
	mkdir -p $(FW_BUILD)
	cmake -S $(FW_C) -B $(FW_BUILD) -DCMAKE_BUILD_TYPE=Release -DPOSEAUG_PYTHON=$(abspath $(PY)) \
	    > $(FW_BUILD)/configure.log 2>&1 || { cat $(FW_BUILD)/configure.log; exit 1; }
	cmake --build $(FW_BUILD) --parallel 2
	cd $(FW_BUILD) && ctest --output-on-failure
	sh $(FW_C)/arm/check_device_build.sh $(FW_BUILD)/arm

test-python: $(STAMP)
	$(PY) -m pytest -q

clean:
	rm -rf $(VENV) build demo_out .pytest_cache
