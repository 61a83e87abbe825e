# helisnake top-level Makefile. Each part adds its rules in mk/<part>.mk and
# appends to TEST_DEPS / BENCH_TARGETS; `make test` and `make demo` set up a
# fresh machine by themselves (apt packages as root, the venv, builds).
.DEFAULT_GOAL := help
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := build
APT_PACKAGES :=
TEST_DEPS :=
BENCH_TARGETS :=
PYTEST_ARGS ?=

include $(sort $(wildcard mk/*.mk))

.PHONY: help setup venv test bench demo clean
help:
	@echo "make demo    the main job on the simulated robot"
	@echo "make test    every test (sets up a fresh machine first)"
	@echo "make bench   benchmarks, figures printed"
	@echo "make clean   remove builds and the venv"

setup: $(BUILD)/.apt-stamp venv
$(BUILD)/.apt-stamp: Makefile $(wildcard mk/*.mk)
	@mkdir -p $(BUILD)
	scripts/setup-apt.sh $(APT_PACKAGES)
	@touch $@

venv: $(VENV)/.stamp
$(VENV)/.stamp: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,plot]'
	@touch $@

test: setup $(TEST_DEPS)
	$(PY) -m pytest $(PYTEST_ARGS)

bench: setup $(BENCH_TARGETS)

clean:
	rm -rf $(BUILD) firmware/build $(VENV) host/*.egg-info
	find host -name '*.so' -delete
