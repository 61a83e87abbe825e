# The mutation gate (docs/mutation.md): cosmic-ray mutates each guarded module of the host in a
# copy of the tree and runs the tests that guard it (pyproject.toml [tool.helisnake.mutation]);
# a score per module, every survivor, and a failure below a module's target. Not part of
# `make test` (it takes tens of minutes); `make bench` runs it. `make mutation MODULES="monitor
# planner"` runs a few. cosmic-ray comes with the venv (the `mutation` extra), so the docs'
# cosmic-ray commands run under test too.
MODULES ?=
MUTATION_JOBS ?= 2  # modules side by side: one per core
BENCH_TARGETS += mutation
.PHONY: mutation
mutation: setup native
	nice -n 10 $(PY) scripts/mutation.py --jobs $(MUTATION_JOBS) $(MODULES)

