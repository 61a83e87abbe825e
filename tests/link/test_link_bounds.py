"""The client's answers where the mutation gate found no test looking (docs/mutation.md):
a bridge that stops after its ACK, the configuration read back, goals for a few joints, a
servo's error byte. Virtual time in sim://."""

import numpy as np
import pytest

from helisnake.link import HandshakeRefused, LinkGarbled, LinkLost
from helisnake.protocol import spec
from helisnake.servo.dxl import GOAL_POSITION, WRITE
from helisnake.servo.mapping import goal_positions


def test_a_bridge_silent_after_its_ack_is_lost_not_garbled(open_sim):
    """The READ is acknowledged, then the bridge says nothing more: no byte came that could
    be noise, so the link is lost (check power and cable), after the one READ allowed."""
    link = open_sim("configured=1&servo_baud=207", retries=0)
    board = link.port.board
    board.bridge_silent_at = board.now + 0.03  # past the ACK, before the first TELEMETRY
    with pytest.raises(LinkLost, match=r"did not deliver telemetry for servo index\(es\) \[1, 2, .*"
                                       r"after 1 READ attempts") as e:
        link.read_telemetry()
    assert not isinstance(e.value, LinkGarbled)


@pytest.mark.parametrize("period, watchdog", [(0.02, 0.5), (0.05, 0.5), (0.9, 2.0)])
def test_the_configuration_reads_back_in_seconds(open_sim, period, watchdog):
    """Sent and read back in whole milliseconds: 0.9 s is 900 ms, 2 s is 2000 ms, exactly."""
    link = open_sim()
    link.configure(watchdog=watchdog, telemetry_period=period, telemetry_mask=3)
    c = link.get_config()
    assert c.telemetry_period == pytest.approx(period, rel=1e-9)
    assert c.watchdog == pytest.approx(watchdog, rel=1e-9)
    assert c.telemetry_mask == 3


def test_goals_for_some_joints_move_those_joints_only(open_sim):
    """set_joints(angles, indices): joint servos 3, 4, 5 (the second joint's roll, pitch,
    yaw) get the goals of those angles; every other joint keeps its goal."""
    link = open_sim()
    robot = link.robot
    ids = np.asarray(robot.joint_ids).ravel()
    before = {int(i): link.port.bus.servo(int(i)).get(GOAL_POSITION) for i in ids}
    angles = np.array([0.2, -0.3, 0.1])
    link.set_joints(angles, indices=[3, 4, 5])
    link.sleep(0.05)
    full = np.zeros((robot.links - 1, 3))
    full[1] = angles
    want = goal_positions(robot, full).ravel()
    for k, i in enumerate(ids):
        got = link.port.bus.servo(int(i)).get(GOAL_POSITION)
        assert got == (want[k] if k in (3, 4, 5) else before[int(i)]), f"servo {i}"
    assert len({int(want[k]) for k in (3, 4, 5)}) == 3


def test_a_servo_that_refuses_a_write_reports_its_error_byte(open_sim):
    """A goal of 1500 is beyond the DX-117's 1023: the servo answers with the range error
    (0x08) and keeps its goal; the status packet's error byte is its fifth."""
    link = open_sim()
    status = link.passthrough(1, WRITE, bytes([GOAL_POSITION, 1500 & 0xFF, 1500 >> 8]))
    assert status.id == 1 and status.error == 0x08 and status.params == b""
    ok = link.passthrough(1, WRITE, bytes([GOAL_POSITION, 0x00, 0x02]))
    assert ok.error == 0


def test_before_1_0_a_bridge_of_another_minor_version_is_refused(open_sim):
    """Firmware 0.x promises nothing between minor versions: a host built for 0.2 refuses the
    bridge's 0.1 and names both; the same minor shakes hands."""
    assert spec.FW_VERSION_MAJOR == 0
    with pytest.raises(HandshakeRefused, match=r"runs firmware 0\.1\.\d+, this host needs 0\.2\.x"):
        open_sim(fw_version=(0, spec.FW_VERSION_MINOR + 1))
    assert open_sim(fw_version=(0, spec.FW_VERSION_MINOR)).identity is not None


def test_a_new_telemetry_period_is_configured_even_when_the_table_matches(open_sim):
    """configure() skips a CONFIG the bridge already holds; a period 30 ms longer is not that."""
    link = open_sim()
    assert link.configure(telemetry_period=0.02, telemetry_mask=3)
    assert not link.configure(telemetry_period=0.02, telemetry_mask=3)
    assert link.configure(telemetry_period=0.05, telemetry_mask=3)
    assert link.get_config().telemetry_period == pytest.approx(0.05)
