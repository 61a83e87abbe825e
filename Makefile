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
	@echo "make demo       the main job: the paper's climb on the simulated robot (sim://)"
	@echo "make demo-avr   the same climb on the real firmware under simavr (simavr://)"
	@echo "make demo-plan  the paper's plan, printed"
	@echo "make test       every test (sets up a fresh machine first)"
	@echo "make bench      benchmarks, figures printed"
	@echo "make sweep      grip planner against the physics twin (helisnake sweep): out/sweep.parquet, out/sweep/"
	@echo "make firmware   build the bridge firmware (firmware/build/helisnake.elf, .hex)"
	@echo "make size       the firmware's flash and RAM use"
	@echo "make flash PROGRAMMER=... PORT=...   program the ATmega128"
	@echo "make fuses PROGRAMMER=... PORT=...   set its fuses"
	@echo "make flash-serial PORT=...           a new application over the host link (its bootloader)"
	@echo "make eeprom-reset PROGRAMMER=... PORT=...   erase the bridge's stored config"
	@echo "make fuzz [FUZZ_SECONDS=60]           libFuzzer on the firmware core"
	@echo "make mutation [MODULES=...]          the mutation gate on the host's safety code (docs/mutation.md)"
	@echo "make capture    a readable bus/host capture of the emulated board"
	@echo "make native     the firmware core as a Python module (sim://)"
	@echo "make setup      Debian packages and .venv only"
	@echo "make clean      remove builds and the venv"

setup: $(BUILD)/.apt-stamp venv
$(BUILD)/.apt-stamp: Makefile $(wildcard mk/*.mk)
	@mkdir -p $(BUILD)
	@scripts/step.sh apt "Debian packages" scripts/setup-apt.sh $(sort $(APT_PACKAGES))
	@touch $@

venv: $(VENV)/.stamp
$(VENV)/.stamp: pyproject.toml
	@test -x $(PY) || scripts/step.sh venv "Python venv $(VENV)" $(PYTHON) -m venv $(VENV)
	@scripts/step.sh pip "helisnake and its Python dependencies into $(VENV)" \
	  sh -c "$(PY) -m pip install --upgrade pip && $(PY) -m pip install -e '.[test,plot,mutation]'"
	@touch $@

test: setup $(TEST_DEPS)
	$(PY) -m pytest $(PYTEST_ARGS)

bench: setup $(BENCH_TARGETS)

clean:
	rm -rf $(BUILD) firmware/build $(VENV) host/*.egg-info
	find host -name '*.so' -delete
