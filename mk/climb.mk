# Climb control, host side: the paper's experiment on the simulated
# robot, on sim:// (in-process core) and simavr:// (the real ELF), and the
# host control-loop bench. `make demo` is the climb on sim://.
BENCH_TARGETS += bench-climb

CLIMB_OUT ?= out
CLIMB_HEIGHT ?= 0.3
CLIMB_AVR_HEIGHT ?= 0.05
CLIMB_ARGS = --pole-diameter 0.145 --pitch 15 --speed 1
.PHONY: demo-climb demo-avr bench-climb
demo: demo-climb

# Pole 0.145 m, pitch 15°, 1 m/min; ends in hold, prints the plant's climb speed (the rise at
# cruise over the time at it), writes a report PNG. The grip is the planner's own
# recommendation, regulated by the squeeze loop (the climb's default): no grip is written here.
# The paper's robot with the height sensor fitted (README, "height sensor"): the climb closes on
# the measured height. By odometry alone the twin's coil, wound up by driving, skids sideways
# under its weight and climbs at −13 % (plant; controller/squeeze.py says why): DEMO_SENSOR=
# runs it so.
DEMO_SENSOR ?= 1
DEMO_ROBOT = $(if $(DEMO_SENSOR),--robot $(CLIMB_OUT)/tof_robot.toml)
DEMO_WORLD = $(if $(DEMO_SENSOR),&sensor=tof)
demo-climb: setup native
	@mkdir -p $(CLIMB_OUT)
	@printf '[height_sensor]\nfitted = true\n' > $(CLIMB_OUT)/tof_robot.toml
	$(VENV)/bin/helisnake climb --port 'sim://?plant=physics$(DEMO_WORLD)' $(DEMO_ROBOT) $(CLIMB_ARGS) --height $(CLIMB_HEIGHT) \
	  --log $(CLIMB_OUT)/climb.csv --summary-json $(CLIMB_OUT)/climb.json
	$(VENV)/bin/helisnake report $(CLIMB_OUT)/climb.csv -o $(CLIMB_OUT)/climb.png

demo-avr: setup sim-harness firmware
	@mkdir -p $(CLIMB_OUT)
	$(VENV)/bin/helisnake climb --port 'simavr://?speed=fast' $(CLIMB_ARGS) --height $(CLIMB_AVR_HEIGHT) \
	  --log $(CLIMB_OUT)/climb-avr.csv --summary-json $(CLIMB_OUT)/climb-avr.json
	$(VENV)/bin/helisnake report $(CLIMB_OUT)/climb-avr.csv -o $(CLIMB_OUT)/climb-avr.png

bench-climb: setup native
	$(PY) -m pytest bench/test_bench_climb.py -q -s -p no:cacheprovider
