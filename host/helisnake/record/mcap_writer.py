"""`climb --record FILE.mcap`: the climb's topics (record/topics.py) in one ROS 2 MCAP file.

An observer composed beside the Recorder in climb_cmd. It is lossless: every
cycle is in the file (the live view, record/live.py, is the lossy one). On the
control thread it only copies the cycle's telemetry into a queue (~20 µs);
building and encoding a cycle's messages takes ~1.5 ms of pure Python, which
would lengthen every 10 ms period, so a writer thread does it. The file uses
the `ros2` profile, `ros2msg` schemas and `cdr` messages: rosbag2's own layout.
"""

from __future__ import annotations

import contextlib
import json
import queue
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from helisnake.controller.climber import ClimbPlan, Cycle
from helisnake.controller.health import Fault, FaultKind
from helisnake.controller.recorder import GroundTruth
from helisnake.errors import ConfigError, HelisnakeError
from helisnake.model.helix import LinkFrames
from helisnake.model.robot import Robot
from helisnake.record.cdr import encode
from helisnake.record.ros2_types import MSGDEFS
from helisnake.record.topics import (POLE, ROBOT_DESCRIPTION, TF_STATIC, ClimbTopics, Message, ServoTable,
                                     Snapshot, snapshot)

# Written once at the start: `ros2 bag play` offers them transient-local, as a
# static_transform_publisher and robot_state_publisher do, so late subscribers
# (robot_state_publisher, RViz) still get them. rosbag2's QoS YAML with the rmw enum values:
# keep last 1, reliable, transient local, automatic liveliness, no deadline or lifespan.
LATCHED = (TF_STATIC, ROBOT_DESCRIPTION, POLE)
_NEVER = "{sec: 2147483647, nsec: 4294967295}"
def _qos(depth: int, durability: int) -> str:
    return (f"- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  deadline: {_NEVER}\n"
            f"  lifespan: {_NEVER}\n  liveliness: 1\n  liveliness_lease_duration: {_NEVER}\n"
            "  avoid_ros_namespace_conventions: false\n")


LATCHED_QOS = _qos(1, 1)
# Every other topic as a default rclcpp publisher offers it (keep last 10, reliable, volatile):
# the ros2 profile asks every channel for its QoS, and `ros2 bag play` falls back on a guess without.
STREAM_QOS = _qos(10, 2)
ROSBAG2_VERSION = 8  # the metadata's layout: offered_qos_profiles as YAML text (Humble)


def qos(topic: str) -> str:
    """The QoS profile `topic` is offered with, as rosbag2 writes it."""
    return LATCHED_QOS if topic in LATCHED else STREAM_QOS


class RecordingFailed(HelisnakeError):
    """The recording could not be written mid-climb (disk full, ...)."""


Truth = Callable[[], tuple[GroundTruth | None, LinkFrames | None]]


class McapRecorder:
    """Writes a climb to `path`; opened (and so refused if unwritable) before any motion.
    `t0` is the stamp of the run's start, s (topics.ClimbTopics.t_ns)."""

    def __init__(self, path: str | Path, robot: Robot, plan: ClimbPlan, table: ServoTable, t0: float,
                 truth: Truth | None = None, simulated_time: bool = False, felt: bool = False) -> None:
        self.path = Path(path)
        try:
            self._file: IO[bytes] = self.path.open("wb")
        except OSError as e:
            raise ConfigError(f"cannot write recording {path}: {e.strerror or e}") from None
        self.topics = ClimbTopics(robot, plan, t0, simulated_time, felt)
        self.table = table
        self.truth = truth
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile=Profile.ROS2, library="helisnake")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._span: list[int] = []  # the first and last log time (ns)
        self._last_t = 0.0  # s into the run: the summary is stamped at the last cycle
        try:
            for m in self.topics.start():
                self.write(m)
            self._file.flush()  # /dev/full or a full disk is refused here, before any motion
        except OSError as e:
            with contextlib.suppress(OSError):  # the unwritten buffer fails its flush again
                self._file.close()
            raise ConfigError(f"cannot write recording {path}: {e.strerror or e}") from None
        self._error: str | None = None  # the writer thread's OSError, raised on the control thread
        # cycles, and the plan on the measured pole (in order: the cycles after it are on its coil)
        self._queue: queue.SimpleQueue[Snapshot | tuple[ClimbPlan, float] | None] = queue.SimpleQueue()
        self._worker = threading.Thread(target=self._run, name="helisnake-mcap", daemon=True)
        self._worker.start()

    def write(self, m: Message) -> None:
        if m.type not in self._schemas:
            self._schemas[m.type] = self._writer.register_schema(
                m.type, SchemaEncoding.ROS2, MSGDEFS[m.type].encode())
        if m.topic not in self._channels:
            self._channels[m.topic] = self._writer.register_channel(
                m.topic, MessageEncoding.CDR, self._schemas[m.type], {"offered_qos_profiles": qos(m.topic)})
            self._types[m.topic] = m.type
        self._writer.add_message(self._channels[m.topic], log_time=m.t_ns, data=encode(m),
                                 publish_time=m.t_ns)
        self._counts[m.topic] = self._counts.get(m.topic, 0) + 1
        self._span = [min(self._span[0], m.t_ns), max(self._span[1], m.t_ns)] if self._span else [m.t_ns, m.t_ns]

    @property
    def fault(self) -> Fault | None:
        """Why the recording can no longer be written; the climb's stop check turns it into HOLD."""
        return None if self._error is None else Fault(FaultKind.OUTPUT, f"recording {self.path}: {self._error}")

    def __call__(self, c: Cycle) -> None:
        if self._error is not None:
            return  # said by `fault`; the climb is on its way to hold
        truth, frames = self.truth() if self.truth is not None else (None, None)
        self._last_t = c.t
        self._queue.put(snapshot(c, self.table, truth, frames))

    def planned(self, plan: ClimbPlan, t: float) -> None:
        """The climb planned on the pole the wrap measured, `t` s into the run (ClimbTopics.planned)."""
        if self._error is None:
            self._queue.put((plan, t))

    def _rosbag2_metadata(self) -> str:
        """The record rosbag2 writes into its own MCAP files: the bag's metadata.yaml (JSON is
        YAML), so `ros2 bag info` and `ros2 bag play` of the bare file find what they expect."""
        start, end = self._span or [0, 0]
        count = sum(self._counts.values())
        name = self.path.name
        return json.dumps({
            "version": ROSBAG2_VERSION, "storage_identifier": "mcap", "relative_file_paths": [name],
            "duration": {"nanoseconds": end - start}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t, "type": self._types[t], "serialization_format": "cdr",
                                    "offered_qos_profiles": qos(t)}, "message_count": n}
                for t, n in self._counts.items()],
            "compression_format": "", "compression_mode": "",
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": end - start}, "message_count": count}],
        }, indent=1)

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is not None:
                continue  # keep draining so close() never waits on a full queue
            try:
                for m in self.topics.cycle(item) if isinstance(item, Snapshot) else self.topics.planned(*item):
                    self.write(m)
            except OSError as e:
                self._error = e.strerror or str(e)

    def close(self, summary: Mapping[str, Any] | None = None) -> None:
        """Write what is queued, the summary (when the climb gave one) and the MCAP footer.
        RecordingFailed when any of the file could not be written."""
        if self._file.closed:
            return
        self._queue.put(None)
        self._worker.join()
        try:
            if self._error is None:
                if summary is not None:
                    self.write(self.topics.summary(self._last_t, summary))
                    # MCAP metadata maps strings to strings: every value as JSON
                    self._writer.add_metadata("climb_summary", {k: json.dumps(v) for k, v in summary.items()})
                self._writer.add_metadata("rosbag2", {"serialized_metadata": self._rosbag2_metadata()})
                self._writer.finish()
            self._file.close()
        except OSError as e:
            self._error = self._error or e.strerror or str(e)
        finally:
            if not self._file.closed:
                try:
                    self._file.close()
                except OSError:
                    pass  # the first error is the one to report
        if self._error is not None:
            raise RecordingFailed(f"recording {self.path}: {self._error}")
