# One-command entry points of the workspace. See README.md.
SHELL := /bin/bash
.DEFAULT_GOAL := help

VENV    := .venv
PYTHON  ?= python3
ROBOT   ?= goergen_3wire
LIVE    ?=
FOXGLOVE_CLIENT := test/foxglove_client
PYTEST_ARGS ?=
SOURCES := $(shell find src -type f \( -name '*.py' -o -name '*.xml' -o -name '*.yaml' -o -name '*.cfg' -o -name '*.md' \) -not -path '*/__pycache__/*' -not -path '*/test/*')

# DDS stays on this machine in every run started from here (override for real deployments).
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export RMW_IMPLEMENTATION ?= rmw_fastrtps_cpp

ACTIVATE := source $(VENV)/bin/activate && source install/setup.bash

.PHONY: help setup demo test benchmark clean

help:
	@echo "make setup   - virtual environment in .venv/, pinned dependencies, colcon build into install/"
	@echo "make demo    - setup, then the simulated robot doing a real task (ROBOT=$(ROBOT)); bag and plots in demo_output/"
	@echo "               LIVE=1: also the Foxglove bridge on ws://127.0.0.1:8765 (the task starts once a client subscribes)"
	@echo "make test    - setup, then the whole test suite"
	@echo "make benchmark - setup, then the benchmark scripts (figures printed, nothing asserted)"

setup: install/.built $(FOXGLOVE_CLIENT)/node_modules/.installed

$(VENV)/.installed: requirements.txt
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --upgrade --quiet pip==24.2
	$(VENV)/bin/python -m pip install --quiet -r requirements.txt
	touch $@

install/.built: $(VENV)/.installed $(SOURCES)
	source $(VENV)/bin/activate && colcon --log-base log build --symlink-install --base-paths src --build-base build --install-base install
	@source $(VENV)/bin/activate && colcon list --base-paths src | grep -v 'ros.ament_python' && { echo "a package is not built as ament_python (check its package.xml)"; exit 1; } || true
	touch $@

# The Foxglove WebSocket client of the bridge's tests (npm packages, pinned by the lock file);
# without node the setup goes on and those tests skip, saying why.
$(FOXGLOVE_CLIENT)/node_modules/.installed: $(FOXGLOVE_CLIENT)/package.json $(FOXGLOVE_CLIENT)/package-lock.json
	@if command -v npm >/dev/null 2>&1; then \
		cd $(FOXGLOVE_CLIENT) && npm ci --no-audit --no-fund --loglevel=error && touch node_modules/.installed; \
	else echo "npm not found: the Foxglove client tests will be skipped (install node >= 18 with npm)"; fi

# Reference firmware (firmware/README.md): the AVR toolchain and simavr from Debian when they are
# missing (as root, as CI runs), then the images, host unit tests and simavr harness in
# firmware/build/ (the firmware tests of `make test` run them).
FIRMWARE_DEBS := gcc-avr avr-libc binutils-avr simavr libsimavr-dev libsimavrparts1
.PHONY: firmware
setup: firmware
firmware:
	@if ! command -v avr-gcc >/dev/null || ! test -f /usr/include/simavr/sim_avr.h; then \
		if [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq --no-install-recommends $(FIRMWARE_DEBS) >/dev/null; \
		else echo "firmware: install $(FIRMWARE_DEBS) (apt-get, as root); until then the firmware tests skip"; fi; fi
	@if command -v avr-gcc >/dev/null && test -f /usr/include/simavr/sim_avr.h; then $(MAKE) -C firmware --no-print-directory; fi

demo: setup
	$(ACTIVATE) && ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-71} python -m sma_bringup.demo --robot $(ROBOT) --output demo_output $(if $(LIVE),--foxglove)

test: setup
	$(ACTIVATE) && python -m pytest $(PYTEST_ARGS)

benchmark: setup
	$(ACTIVATE) && for b in benchmarks/*.py; do echo "== $$b"; ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-72} python $$b || exit 1; done

clean:
	rm -rf build install log
