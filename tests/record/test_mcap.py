"""`climb --record`: the MCAP read back by rosbags (its own MCAP parser and CDR decoder, with
ROS 2 Humble's stock types: no code shared with the writer) must match the CSV log of the same run."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from helisnake.cli import main  # noqa: E402
from helisnake.controller.log import COLUMNS, read_log  # noqa: E402
from helisnake.model.kinematics import forward_kinematics  # noqa: E402
from helisnake.model.robot import default_robot  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
PER_CYCLE = {
    "/joint_states": "sensor_msgs/msg/JointState", "/joint_goals": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage", "/climb/phase": "std_msgs/msg/String",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray", "/climb/height": "std_msgs/msg/Float64MultiArray",
    "/plant/state": "sensor_msgs/msg/JointState", "/plant/slip": "std_msgs/msg/Float64MultiArray",
    "/clock": "rosgraph_msgs/msg/Clock",  # sim:// runs on simulated time
    "/climb/grip": "std_msgs/msg/Float64MultiArray",
}
ONCE = {"/robot_description": "std_msgs/msg/String", "/tf_static": "tf2_msgs/msg/TFMessage",
        "/pole": "visualization_msgs/msg/MarkerArray", "/climb/summary": "std_msgs/msg/String"}
NAMES = [f"joint_{j}_{a}" for j in range(1, 7) for a in ("roll", "pitch", "yaw")] + [f"wheel_{i}" for i in range(1, 8)]


def climb(tmp_path: Path, url: str, height: float) -> tuple[int, Path]:
    # the pole given: left out, it is felt, and the recording would draw the wrap's provisional
    # pole (issue 16: not yet the measured one)
    rc = main(["climb", "--port", url, "--pole-diameter", "0.145", "--height", str(height),
               "--log", str(tmp_path / "c.csv"),
               "--record", str(tmp_path / "c.mcap"), "--summary-json", str(tmp_path / "s.json")])
    return rc, tmp_path


def read_bag(path: Path, qos: dict | None = None) -> tuple[dict[str, str], dict[str, list]]:
    types: dict[str, str] = {}
    msgs: dict[str, list] = {}
    with Reader(path) as r:
        for conn in r.connections:
            types[conn.topic] = conn.msgtype
            if qos is not None:
                qos[conn.topic] = conn.ext.offered_qos_profiles
        for conn, t, raw in r.messages():
            msgs.setdefault(conn.topic, []).append((t, TYPESTORE.deserialize_cdr(raw, conn.msgtype)))
    return types, msgs


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    rc, _ = climb(d, "sim://", 0.05)
    assert rc == 0
    with open(d / "c.csv", newline="") as f:
        csv = read_log(f)
    return d, csv, *read_bag(d / "c.mcap")


def stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def close(a: float, b: float) -> bool:
    """a, full precision, is b as the CSV keeps it (6 significant digits)."""
    return (math.isnan(a) and math.isnan(b)) or float(f"{a:.6g}") == b


def test_topics_types_and_counts_match_the_log(run):
    _, csv, types, msgs = run
    rows = len(csv["t_s"])
    assert rows > 100
    assert {t: types[t] for t in PER_CYCLE} == PER_CYCLE
    assert {t: types[t] for t in ONCE} == ONCE
    for topic in PER_CYCLE:
        assert len(msgs[topic]) == rows, topic
    for topic in ONCE:
        assert len(msgs[topic]) == 1, topic
    # ground truth poses exist once the chain has coiled enough to have a screw axis
    assert 0 < len(msgs["/plant/link_poses"]) <= rows


def test_stamps_phase_and_diagnostics_match_the_log_rows(run):
    _, csv, _, msgs = run
    t_csv = np.asarray(csv["t_s"])
    stamps = np.array([stamp(m) for _, m in msgs["/diagnostics"]])
    log_times = np.array([t for t, _ in msgs["/diagnostics"]]) * 1e-9
    assert np.allclose(stamps, log_times, atol=1e-9)
    assert np.allclose(stamps - stamps[0], t_csv - t_csv[0], atol=2e-5)
    clock = np.array([m.clock.sec + 1e-9 * m.clock.nanosec for _, m in msgs["/clock"]])
    assert np.array_equal(clock, stamps)  # /clock: the simulated time each cycle is stamped with
    assert [m.data for _, m in msgs["/climb/phase"]] == csv["phase"]
    for i, (_, m) in enumerate(msgs["/diagnostics"]):
        (status,) = m.status
        values = {kv.key: kv.value for kv in status.values}
        assert list(values) == list(COLUMNS)
        assert status.level == (2 if csv["fault"][i] else 0)
        for c in COLUMNS:
            if c in ("phase", "fault"):
                assert values[c] == csv[c][i]
            else:
                assert close(float(values[c]), csv[c][i]), (i, c)


def test_joint_states_are_the_25_servos_in_si_and_match_the_log(run):
    _, csv, _, msgs = run
    rows = len(csv["t_s"])
    for i, (_, m) in enumerate(msgs["/joint_states"]):
        assert list(m.name) == NAMES
        assert len(m.position) == len(m.velocity) == len(m.effort) == 25
        wheels = m.velocity[18:]
        known = wheels[np.isfinite(wheels)]
        # The log's wheel speed is odometry's: a wheel not read since the command last changed
        # counts at the command. Once the command has stood for longer than a round of the
        # 25-servo telemetry (0.25 s at 100 Hz), it is the mean of what the wheels reported.
        cmd = csv["wheel_cmd_rad_s"][max(0, i - 50):i + 1]
        if i >= 50 and min(cmd) == max(cmd) and known.size == 7:
            assert close(float(known.mean()), csv["wheel_meas_rad_s"][i]), i
        # load_max is the largest |effort| as a share of the 3.7 N·m stall torque
        eff = np.abs(m.effort[np.isfinite(m.effort)])
        if eff.size:
            assert close(float(eff.max()) / 3.7, csv["load_max"][i])
    goals = [m for _, m in msgs["/joint_goals"]]
    assert all(close(float(g.velocity[20]), w) for g, w in zip(goals, csv["wheel_cmd_rad_s"], strict=True))
    last = msgs["/joint_states"][rows - 1][1]
    assert np.all(np.isfinite(last.position)) and np.all(np.abs(last.position[:18]) < math.radians(100))


def test_ground_truth_matches_the_log(run):
    _, csv, _, msgs = run
    for i, (_, m) in enumerate(msgs["/plant/state"]):
        assert list(m.name) == ["coil_height", "coil_angle"]
        assert close(float(m.position[0]), csv["height_m"][i])
        assert close(float(m.velocity[0]), csv["plant_speed_m_s"][i])
    for i, (_, m) in enumerate(msgs["/plant/slip"]):
        assert close(float(m.data[0]), csv["slip_m_s"][i])


def compose(transforms: list, parent: str, child: str) -> np.ndarray:
    """parent -> child as a 4x4 by walking the tf tree up from the child."""
    from scipy.spatial.transform import Rotation

    by_child = {t.child_frame_id: t for t in transforms}
    out = np.eye(4)
    frame = child
    while frame != parent:
        t = by_child[frame]
        m = np.eye(4)
        q = t.transform.rotation
        m[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
        tr = t.transform.translation
        m[:3, 3] = [tr.x, tr.y, tr.z]
        out = m @ out
        frame = t.header.frame_id
    return out


def test_tf_link_frames_are_helisnake_fk_of_the_joint_states(run):
    _, _, _, msgs = run
    robot = default_robot()
    static = list(msgs["/tf_static"][0][1].transforms)
    for k in (len(msgs["/tf"]) // 2, len(msgs["/tf"]) - 1):
        tf = list(msgs["/tf"][k][1].transforms) + static
        q = np.asarray(msgs["/joint_states"][k][1].position[:18]).reshape(6, 3)
        fk = forward_kinematics(np.eye(3), np.zeros(3), q, robot.link_length)
        base = compose(tf, "world", "link_1")
        for i in range(robot.links):
            t = np.linalg.inv(base) @ compose(tf, "world", f"link_{i + 1}")
            assert np.abs(t[:3, 3] - fk.midpoints[i]).max() < 1e-9
            assert np.abs(t[:3, :3] - fk.rotations[i]).max() < 1e-9


def test_static_topics_summary_and_pole(run):
    d, _, _, msgs = run
    urdf = msgs["/robot_description"][0][1].data
    assert urdf.startswith("<?xml") and 'name="joint_6_yaw"' in urdf
    (marker,) = msgs["/pole"][0][1].markers
    assert marker.header.frame_id == "world" and marker.type == 3  # standing on world's z, up the pole
    assert (marker.pose.orientation.w, marker.pose.position.x, marker.pose.position.y) == (1.0, 0.0, 0.0)
    assert marker.scale.x == pytest.approx(0.145)
    summary = json.loads(msgs["/climb/summary"][0][1].data)
    assert summary == json.loads((d / "s.json").read_text())
    # and as the file's metadata record, read with mcap's own reader
    from mcap.reader import make_reader

    with open(d / "c.mcap", "rb") as f:
        (meta,) = [m for m in make_reader(f).iter_metadata() if m.name == "climb_summary"]
    assert {k: json.loads(v) for k, v in meta.metadata.items()} == summary


def test_report_reads_the_recording_like_the_log(run, capsys):
    d, _, _, _ = run
    capsys.readouterr()
    assert main(["report", str(d / "c.csv"), "-o", str(d / "a.png")]) == 0
    from_csv = capsys.readouterr().out.split("(")[1]
    assert main(["report", str(d / "c.mcap"), "-o", str(d / "b.png")]) == 0
    assert capsys.readouterr().out.split("(")[1] == from_csv
    assert (d / "b.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("cut", [10, 100])
def test_report_of_a_recording_cut_before_any_cycle_is_one_line(run, tmp_path, capsys, cut):
    d, _, _, _ = run
    data = (d / "c.mcap").read_bytes()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[:cut])
    capsys.readouterr()
    assert main(["report", str(bad), "-o", str(tmp_path / "x.png")]) == 1
    out, err = capsys.readouterr()
    assert err.startswith("helisnake: error: ") and err.count("\n") == 1 and "Traceback" not in err


def diagnostics_kept(path: Path) -> int:
    """Whole /diagnostics messages in a cut-off file, counted by mcap's own stream reader, which
    report's recovery uses too (the independent count below is rosbags' on the whole file)."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    topics, n = {}, 0
    with open(path, "rb") as f:
        try:
            for r in StreamReader(f).records:
                if isinstance(r, Channel):
                    topics[r.id] = r.topic
                elif isinstance(r, Message) and topics.get(r.channel_id) == "/diagnostics":
                    n += 1
        except Exception:  # noqa: BLE001 - the cut: whatever the reader raises there
            pass
    return n


@pytest.mark.parametrize("cut", [0.5, 0.9, 0.999])
def test_report_recovers_a_truncated_recording_and_says_what_it_lost(run, tmp_path, capsys, cut):
    d, csv, _, msgs = run
    data = (d / "c.mcap").read_bytes()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[: int(len(data) * cut)])
    capsys.readouterr()
    assert main(["report", str(bad), "-o", str(tmp_path / "x.png")]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    kept = diagnostics_kept(bad)
    assert 0 < kept <= len(msgs["/diagnostics"]) == len(csv["t_s"])
    assert f"({kept} rows, " in out and f"{kept} cycles to t = {csv['t_s'][kept - 1]:.2f} s recovered" in out
    lost, size = (int(x) for x in re.search(r"its last (\d+) of (\d+) bytes", out).groups())
    assert size == bad.stat().st_size and 0 < lost < size
    assert "cut off" in out
    assert ("the climb's summary with them" in out) == (cut < 0.99)  # the summary is the last message


def test_every_cut_point_is_recovered_or_refused_in_one_line(run, tmp_path):
    """Issue 22 found struct.error at 8 of 719 cut points: 400 cut points here, each recovered
    (no more rows than the whole file's, in order) or a ValueError that report says in one line."""
    from helisnake.record.mcap_reader import read_recording

    d, csv, _, _ = run
    data = (d / "c.mcap").read_bytes()
    bad = tmp_path / "cut.mcap"
    recovered = 0
    for k in range(1, 401):
        bad.write_bytes(data[: len(data) * k // 401])
        try:
            rec = read_recording(bad)
        except ValueError as e:
            assert "\n" not in str(e)
            continue
        recovered += 1
        n = len(rec.cols["t_s"])
        assert rec.lost is not None and n <= len(csv["t_s"])
        assert rec.cols["phase"] == csv["phase"][:n]
    assert recovered > 300


def test_fault_is_recorded_with_its_reason(tmp_path):
    rc, d = climb(tmp_path, "sim://?overload=23&overload_at=2", 0.3)
    assert rc == 1
    _, msgs = read_bag(d / "c.mcap")
    faults = [m.status[0] for _, m in msgs["/diagnostics"] if m.status[0].level == 2]
    assert faults and "wheel 3 (id 23) error 0x20: overload" in faults[0].message
    assert msgs["/climb/phase"][-1][1].data == "hold"
    assert json.loads(msgs["/climb/summary"][0][1].data)["faults"][0]["kind"] == "overload"


def test_unwritable_record_path_is_refused_before_any_motion(tmp_path, capsys):
    # a missing directory is made (cli/outputs.py make_parent); one that cannot be is refused
    (tmp_path / "file").write_text("a file where the directory would go")
    rc = main(["climb", "--height", "0.05", "--record", str(tmp_path / "file" / "missing" / "c.mcap")])
    out, err = capsys.readouterr()
    assert rc == 1
    assert err.count("\n") == 1 and "cannot write --record" in err and "cannot make its directory" in err
    assert "wrap" not in out and "connect" not in out


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_a_full_disk_is_refused_before_any_motion(tmp_path, capsys):
    rc = main(["climb", "--port", "sim://", "--height", "0.3", "--record", "/dev/full"])
    out, err = capsys.readouterr()
    assert rc == 1
    assert err == "helisnake: error: cannot write recording /dev/full: No space left on device\n"
    assert "wrap" not in out and "connect" not in out


FULL_MID_CLIMB = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
from helisnake.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_full_disk_mid_climb_ends_in_hold_with_one_line(tmp_path):
    """The disk fills after the start: every file of the process may grow to 200 kB only
    (RLIMIT_FSIZE), so the recording's writes fail a few seconds into the climb."""
    import subprocess
    import sys

    summary, rec = tmp_path / "s.json", tmp_path / "c.mcap"
    p = subprocess.run([sys.executable, "-c", FULL_MID_CLIMB, "climb", "--port", "sim://", "--height", "0.3",
                        "--record", str(rec), "--summary-json", str(summary)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 1
    assert p.stderr == f"helisnake: error: recording {rec}: File too large; the robot was left in hold\n"
    s = json.loads(summary.read_text())
    assert s["in_hold"] and not s["reached"]
    assert f"recording {rec}: File too large" in s["faults"][0]["message"]


def test_tf_puts_the_coil_around_the_pole(run):
    """world -> link_i at the end (holding, coiled): every wheel contact on the pole's surface (the
    pole is world's z axis, REP-103), give or take what the grip squeezes (the kinematic plant's
    coil is rigid, its ends ramped: its contacts spread about the surface), the base link risen
    along z by the odometry."""
    d, csv, _, msgs = run
    squeeze = json.loads((d / "s.json").read_text())["inputs"]["squeeze_m"]
    robot = default_robot()
    static = list(msgs["/tf_static"][0][1].transforms)
    tf = list(msgs["/tf"][-1][1].transforms) + static
    pole_radius = 0.145 / 2
    for i in range(robot.links):
        t = compose(tf, "world", f"link_{i + 1}")
        contact = t[:3, 3] - robot.wheel_offset * t[:3, 1]
        assert abs(math.hypot(contact[0], contact[1]) - pole_radius) <= 2.5 * squeeze + 1e-3
    start = compose(list(msgs["/tf"][0][1].transforms) + static, "world", "link_1")
    end = compose(tf, "world", "link_1")
    assert end[2, 3] - start[2, 3] == pytest.approx(csv["odometry_m"][-1], abs=1e-5)
    # the chain of REP-105: world -> odom -> base_link -> link_1 (the URDF's root)
    parents = {t.child_frame_id: t.header.frame_id for t in tf}
    assert (parents["link_1"], parents["base_link"], parents["odom"]) == ("base_link", "odom", "world")
    assert parents["pole"] == "world"


def test_the_twin_records_its_joint_torques_and_link_poses(tmp_path):
    pytest.importorskip("mujoco")
    summary = tmp_path / "s.json"
    main(["climb", "--port", "sim://?plant=physics", "--height", "0.02", "--record", str(tmp_path / "p.mcap"),
          "--summary-json", str(summary)])
    types, msgs = read_bag(tmp_path / "p.mcap")
    assert types["/plant/joint_torques"] == "sensor_msgs/msg/JointState"
    assert len(msgs["/plant/joint_torques"]) == len(msgs["/diagnostics"])
    torques = np.array([m.effort for _, m in msgs["/plant/joint_torques"]]).reshape(-1, 6, 3)
    peak = np.abs(torques).max(axis=(0, 1))
    s = json.loads(summary.read_text())["plant"]["max_joint_torque_nm"]
    assert peak == pytest.approx([s["roll"], s["pitch"], s["yaw"]], rel=1e-12)
    # link poses from the moment the coil is let go onto the pole, in world (z up the pole)
    robot = default_robot()
    first = msgs["/plant/link_poses"][0][1]
    assert first.header.frame_id == "world" and len(first.poses) == robot.links
    radius = 0.145 / 2 + robot.wheel_offset
    for k, pose in enumerate(first.poses):
        assert math.hypot(pose.position.x, pose.position.y) == pytest.approx(radius, abs=2e-3)
        if k:
            rise = pose.position.z - first.poses[k - 1].position.z
            assert rise == pytest.approx(robot.link_length * math.sin(math.radians(15)), abs=2e-3)
    grip = [m.data[2] for _, m in msgs["/plant/slip"]]
    assert min(g for g in grip if math.isfinite(g)) == pytest.approx(
        json.loads(summary.read_text())["plant"]["min_grip_margin"], abs=1e-12)


def test_without_a_plant_there_is_no_ground_truth(tmp_path):
    """What a real robot records: everything but the /plant topics. (With no world the wheels
    carry no weight, so the monitor holds in the settle: the recording is complete all the same.)"""
    rc, d = climb(tmp_path, "sim://?plant=none", 0.02)
    assert rc == 1
    types, msgs = read_bag(d / "c.mcap")
    assert set(types) == set(PER_CYCLE) - {"/plant/state", "/plant/slip"} | set(ONCE)
    assert "/clock" in types  # sim://?plant=none still runs on simulated time
    with open(d / "c.csv", newline="") as f:
        rows = len(read_log(f)["t_s"])
    assert all(len(msgs[t]) == rows for t in types if t not in ONCE)


def test_static_topics_are_offered_transient_local(run):
    """As a static_transform_publisher offers them, so `ros2 bag play` latches them."""
    from rosbags.interfaces import QosDurability, QosReliability

    d, _, _, _ = run
    qos: dict = {}
    read_bag(d / "c.mcap", qos)
    for topic in ("/tf_static", "/robot_description", "/pole"):
        (profile,) = qos[topic]
        assert profile.durability == QosDurability.TRANSIENT_LOCAL
        assert profile.reliability == QosReliability.RELIABLE and profile.depth == 1
    # every other channel too, as a default publisher offers it: the ros2 profile asks each for its QoS
    for topic in set(qos) - {"/tf_static", "/robot_description", "/pole"}:
        (profile,) = qos[topic]
        assert profile.durability == QosDurability.VOLATILE, topic
        assert profile.reliability == QosReliability.RELIABLE and profile.depth == 10, topic


def test_the_file_has_rosbag2s_metadata_record(run):
    """The "rosbag2" metadata record rosbag2 writes into its MCAP files, parsed as YAML (ruamel,
    which rosbags brings) and checked against what rosbags' own MCAP reader counts."""
    from mcap.reader import make_reader
    from rosbags.interfaces import QosDurability
    from rosbags.rosbag2.metadata import parse_qos
    from ruamel.yaml import YAML

    d, _, types, msgs = run
    with open(d / "c.mcap", "rb") as f:
        (meta,) = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    info = YAML(typ="safe").load(meta.metadata["serialized_metadata"])
    assert info["storage_identifier"] == "mcap" and info["relative_file_paths"] == ["c.mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {t: len(m) for t, m in msgs.items()}
    assert info["message_count"] == sum(counts.values())
    times = [t for m in msgs.values() for t, _ in m]
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert info["duration"]["nanoseconds"] == max(times) - min(times)
    for t in info["topics_with_message_count"]:
        md = t["topic_metadata"]
        assert md["type"] == types[md["name"]] and md["serialization_format"] == "cdr"
        (profile,) = parse_qos(md["offered_qos_profiles"])
        latched = md["name"] in ("/tf_static", "/robot_description", "/pole")
        assert profile.durability == (QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE)
