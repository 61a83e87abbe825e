# The twin: MuJoCo rigid-body plant behind sim://?plant=physics. Its bench measures
# the paper's climb in the plant, the 30 s hold and the real-time factor; demo-twin-check makes
# `make demo` fail when the plant's climb speed is off the commanded speed by more than 5 % (issue 16).
BENCH_TARGETS += bench-twin
DEMO_SPEED_TOLERANCE ?= 0.05
.PHONY: bench-twin demo-twin-check
bench-twin: setup
	$(PY) -m pytest bench/test_bench_twin.py -q -s -p no:cacheprovider -o timeout=900

demo: demo-twin-check
demo-twin-check: demo-climb
	$(PY) -c "import json,sys; p=json.load(open('$(CLIMB_OUT)/climb.json'))['plant']; v=p['mean_climb_speed_m_per_min']; \
	t=json.load(open('$(CLIMB_OUT)/climb.json'))['target_speed_m_per_min']; ok=v is not None and abs(v/t-1)<=$(DEMO_SPEED_TOLERANCE); \
	print(f'plant climb speed {v} m/min against {t:g} commanded: ' + ('within' if ok else 'OFF BY MORE THAN') + ' $(DEMO_SPEED_TOLERANCE) of it'); sys.exit(0 if ok else 1)"

# Endurance on the twin: a 30-minute hold, the unguarded hold to its alarm, a 3 m climb;
# figures to build/bench/endurance-*.png
BENCH_TARGETS += bench-endurance
.PHONY: bench-endurance
bench-endurance: setup native
	$(PY) -m pytest bench/test_bench_endurance.py -q -s -p no:cacheprovider -o timeout=1800
