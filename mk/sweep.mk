# Sweeps on the physics twin (helisnake sweep, docs/sweep.md). `make sweep`: the grip analysis
# against the twin, bench/sweep.toml -> out/sweep.parquet and its report in out/sweep/ (the
# committed one is bench/SWEEP.md). Not part of `make test`: it runs minutes of MuJoCo. A sweep
# stopped part way goes on where it stopped (--resume); after a code change remove the file.
# bench-sweep: the runner's overhead, 2 workers against 1, Dask against the local pool.
SWEEP_SPEC ?= bench/sweep.toml
SWEEP_OUT ?= out/sweep
SWEEP_WORKERS ?= 2
BENCH_TARGETS += bench-sweep bench-sensitivity
.PHONY: sweep bench-sweep bench-sensitivity
sweep: setup native
	@mkdir -p $(dir $(SWEEP_OUT))
	$(VENV)/bin/helisnake sweep $(SWEEP_SPEC) -o $(SWEEP_OUT).parquet --workers $(SWEEP_WORKERS) --resume
	$(VENV)/bin/helisnake sweep report $(SWEEP_OUT).parquet -o $(SWEEP_OUT)

bench-sweep: setup native
	$(PY) -m pytest bench/test_bench_sweep.py -q -s -p no:cacheprovider -o timeout=1200

# bench-sensitivity: the closed-loop grip at 0.7, 1, 1.3 times the twin's deadband, punch and
# contact softness (bench/sens-*.toml, issue 16 §5): no outcome flips, each the committed one
bench-sensitivity: setup native
	$(PY) -m pytest bench/test_bench_sensitivity.py -q -s -p no:cacheprovider -o timeout=2400
