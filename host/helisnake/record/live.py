"""`climb --foxglove [PORT]`: the recording's topics served live over the Foxglove WebSocket protocol.

The control loop must never wait for a viewer, so the observer does O(1) work
on the control thread: at most MAX_RATE_HZ times a second (and on every fault)
it snapshots the cycle into a bounded queue that drops its oldest entry when
full; other cycles it skips. A worker thread takes the newest snapshot (older
ones are dropped and counted), builds and encodes its
messages (record/topics.py, the same topics and CDR as the MCAP file) and hands
them to foxglove-sdk, whose server runs on its own threads and keeps a bounded
backlog per client, so a slow or vanished client costs the loop nothing. The
rate cap also bounds the worker's share of the interpreter, which the control
thread needs too.

The URDF is on /robot_description and offered as the asset ROBOT_ASSET; the
start-up topics (URDF, tf_static, pole) are sent again every STATIC_PERIOD_S
so a viewer that connects mid-climb still gets them.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import foxglove

from helisnake.controller.climber import ClimbPlan, Cycle
from helisnake.errors import ConfigError
from helisnake.model.robot import Robot
from helisnake.record.cdr import encode
from helisnake.record.mcap_writer import Truth
from helisnake.record.ros2_types import MSGDEFS
from helisnake.record.topics import (PLANT_PREFIX, TOPIC_TYPES, ClimbTopics, Message, ServoTable, Snapshot,
                                     snapshot)

QUEUE_CYCLES = 16  # snapshots held for the worker; older ones are dropped
MAX_RATE_HZ = 25.0  # cycles published per second, at most
STATIC_PERIOD_S = 1.0
ROBOT_ASSET = "package://helisnake/robot.urdf"


class LiveView:
    """Serves a climb on ws://host:port; the server is up (or refused) before any motion."""

    def __init__(self, port: int, robot: Robot, plan: ClimbPlan, table: ServoTable, t0: float,
                 truth: Truth | None = None, host: str = "127.0.0.1", simulated_time: bool = False,
                 felt: bool = False) -> None:
        self.topics = ClimbTopics(robot, plan, t0, simulated_time, felt)
        self._static = self.topics.start()
        self._planned: tuple[ClimbPlan, float] | None = None  # the plan on the measured pole, for the worker
        self._urdf = self._static[0].data["data"].encode()
        self._context = foxglove.Context()
        # Every channel exists before the server does, so a client's first advertise lists them
        # all (a channel created while a client subscribes can be refused as unknown).
        self._channels = {
            topic: foxglove.Channel(topic, schema=foxglove.Schema(name=t, encoding="ros2msg",
                                                                  data=MSGDEFS[t].encode()),
                                    message_encoding="cdr", context=self._context)
            for topic, t in TOPIC_TYPES.items() if truth is not None or not topic.startswith(PLANT_PREFIX)}
        try:
            self.server = foxglove.start_server(name=f"helisnake {robot.name}", host=host, port=port,
                                                context=self._context, asset_handler=self._asset)
        except RuntimeError as e:
            raise ConfigError(f"--foxglove {host}:{port}: {str(e).removeprefix('FoxgloveError: ')}") from None
        self.host, self.port = host, self.server.port
        self._last_t: float | None = None  # the newest cycle published, for the summary's stamp
        self._next_snapshot = 0.0  # monotonic time before which cycles are not even snapshotted
        self.table = table
        self.truth = truth
        self.dropped = 0  # cycles snapshotted but never published (a full queue, or not the newest)
        self._queue: deque[Snapshot] = deque(maxlen=QUEUE_CYCLES)
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._run, name="helisnake-foxglove", daemon=True)
        self._worker.start()

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def _asset(self, uri: str) -> bytes | None:
        return self._urdf if uri == ROBOT_ASSET else None

    # ------------------------------------------------------------ control thread
    def __call__(self, c: Cycle) -> None:
        now = time.monotonic()
        if now < self._next_snapshot and c.fault is None:
            return  # the worker would drop it: skip the copy (a fault is always shown)
        self._next_snapshot = now + 1.0 / MAX_RATE_HZ
        truth, frames = self.truth() if self.truth is not None else (None, None)
        if len(self._queue) == QUEUE_CYCLES:
            self.dropped += 1  # deque(maxlen) drops the oldest on append
        self._queue.append(snapshot(c, self.table, truth, frames))
        self._wake.set()

    def planned(self, plan: ClimbPlan, t: float) -> None:
        """The climb planned on the pole the wrap measured, `t` s into the run: the worker takes
        it before its next cycle (ClimbTopics.planned), and the pole joins the start-up topics."""
        self._planned = (plan, t)
        self._next_snapshot = 0.0  # publish it with the next cycle
        self._wake.set()

    def close(self, summary: Mapping[str, Any] | None = None) -> None:
        """Publish what is queued and the summary, then stop the worker and the server."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._wake.set()
        self._worker.join(timeout=5.0)
        if summary is not None and self._last_t is not None:
            self._publish(self.topics.summary(self._last_t, summary))
        self.server.stop()

    # ------------------------------------------------------------ worker thread
    def _publish(self, m: Message) -> None:
        self._channels[m.topic].log(encode(m), log_time=m.t_ns)

    def _run(self) -> None:
        next_static = 0.0
        period = 1.0 / MAX_RATE_HZ
        while True:
            self._wake.wait(timeout=STATIC_PERIOD_S)
            self._wake.clear()
            stopping = self._stop.is_set()
            now = time.monotonic()
            planned, self._planned = self._planned, None
            if planned is not None:
                self._static = self._static + self.topics.planned(*planned)
                next_static = 0.0
            if now >= next_static:
                next_static = now + STATIC_PERIOD_S
                for m in self._static:
                    self._publish(m)
            pending = []
            while self._queue:  # popleft and append are atomic: the control thread may go on
                pending.append(self._queue.popleft())
            # the newest cycle and any fault: a viewer needs no more than MAX_RATE_HZ, and each
            # build takes ~1.5 ms of the interpreter the control thread also needs
            keep = [snap for snap in pending[:-1] if snap.cycle.fault is not None] + pending[-1:]
            self.dropped += len(pending) - len(keep)
            for snap in keep:
                self._last_t = snap.cycle.t
                for m in self.topics.cycle(snap):
                    self._publish(m)
            if stopping:
                return
            time.sleep(max(0.0, period - (time.monotonic() - now)))
