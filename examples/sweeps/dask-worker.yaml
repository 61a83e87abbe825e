# Dask worker settings for helisnake sweeps: a case is one CPU-bound thread for seconds,
# and the worker's own housekeeping competes with it for the GIL and the core. Measured
# on one worker (the CPU its other threads spend, against the case's own thread):
# defaults +11-20 %; without the profiler +9 %; also without the 20 ms tick +3 %; also
# with the monitors at 5 s +1.2 %. None of these is needed to run or retry cases.
# Use it on every worker: DASK_CONFIG=examples/sweeps/dask-worker.yaml dask worker ...
# or copy it into ~/.config/dask/ on each worker machine (docs/sweep.md).
distributed:
  worker:
    profile:
      enabled: false        # the statistical profiler samples the case's thread every 10 ms
    memory:
      monitor-interval: 5s  # was 100 ms; a case's memory is small and steady
  admin:
    tick:
      interval: 1s          # was 20 ms: the event loop's blocked-loop watchdog
    system-monitor:
      interval: 5s          # was 500 ms: CPU/memory/network figures for the dashboard
