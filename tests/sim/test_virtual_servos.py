"""Virtual servos and bus against ROBOTIS dynamixel-sdk as the independent reference."""
import math

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncWrite, Protocol1PacketHandler

from helisnake.sim import servo as sv
from helisnake.sim.bus import VirtualBus, default_bus, instruction_packet
from sdk_port import VirtualBusPort

ph = Protocol1PacketHandler()


@pytest.fixture
def bus():
    return default_bus(baud=1)


@pytest.fixture
def port(bus):
    return VirtualBusPort(bus, 1_000_000)


def test_ping_reports_model_of_every_servo(bus, port):
    for i in range(1, 19):
        model, res, err = ph.ping(port, i)
        assert (res, err, model) == (COMM_SUCCESS, 0, 117)
    for i in range(21, 28):
        model, res, err = ph.ping(port, i)
        assert (res, err, model) == (COMM_SUCCESS, 0, 28)
    _, res, _ = ph.ping(port, 19)
    assert res == COMM_RX_TIMEOUT


def test_read_control_table_defaults(port):
    assert ph.read1ByteTxRx(port, 3, sv.ID)[:2] == (3, COMM_SUCCESS)
    assert ph.read1ByteTxRx(port, 3, sv.RETURN_DELAY)[0] == 250
    assert ph.read2ByteTxRx(port, 3, sv.CCW_LIMIT)[0] == 1023
    assert ph.read2ByteTxRx(port, 22, sv.CCW_LIMIT)[0] == 0      # wheel mode
    assert ph.read1ByteTxRx(port, 3, sv.STATUS_RETURN_LEVEL)[0] == 2
    assert ph.read1ByteTxRx(port, 3, sv.PRESENT_VOLTAGE)[0] == 160


def test_write_goal_moves_at_speed_limit(bus, port):
    s = bus.servo(5)
    assert ph.write2ByteTxRx(port, 5, sv.MOVING_SPEED, 100)[:2] == (COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 5, sv.GOAL_POSITION, 612)[:2] == (COMM_SUCCESS, 0)
    t0 = bus.now
    bus.advance_to(t0 + 0.5)
    # 100 units * 0.111 rpm = 66.6 deg/s -> 0.5 s = 33.3 deg = 113.6 units, capped at the goal
    assert s.get(sv.PRESENT_POSITION) == 612
    bus.advance_to(t0 + 0.5)
    ph.write2ByteTxRx(port, 5, sv.GOAL_POSITION, 412)
    t1 = bus.now
    bus.advance_to(t1 + 0.2)
    expected = 612 - 100 * 0.111 * 6 * 0.2 * 1023 / 300
    assert s.get(sv.PRESENT_POSITION) == pytest.approx(expected, abs=1.0)
    speed, res, _ = ph.read2ByteTxRx(port, 5, sv.PRESENT_SPEED)
    assert res == COMM_SUCCESS and speed == 0x400 | 100      # CW while position falls
    assert ph.read1ByteTxRx(port, 5, sv.MOVING)[0] == 1


def test_wheel_mode_speed_follows_command_with_direction_bit(bus, port):
    ph.write2ByteTxRx(port, 23, sv.MOVING_SPEED, 1024 + 300)
    bus.advance_to(bus.now + 0.01)
    assert ph.read2ByteTxRx(port, 23, sv.PRESENT_SPEED)[0] == 1024 + 300
    assert bus.servo(23).speed_rad_s == pytest.approx(-300 * 0.111 * 2 * math.pi / 60)
    assert ph.read1ByteTxRx(port, 23, sv.MOVING)[0] == 1


def test_dx117_has_no_wheel_mode(bus, port):
    ph.write2ByteTxRx(port, 2, sv.CCW_LIMIT, 0)       # both limits 0 now: stored
    assert ph.read2ByteTxRx(port, 2, sv.CCW_LIMIT)[0] == 0
    res, err = ph.write2ByteTxRx(port, 2, sv.MOVING_SPEED, 1500)
    assert err == sv.ERR_RANGE                        # >1023 is no wheel command
    res, err = ph.write2ByteTxRx(port, 2, sv.GOAL_POSITION, 512)
    assert err == sv.ERR_ANGLE
    assert not bus.servo(2).wheel_mode


def test_sync_write_reaches_each_servo_without_reply(bus, port):
    gsw = GroupSyncWrite(port, ph, sv.GOAL_POSITION, 4)
    for i in range(1, 19):
        goal, speed = 300 + 20 * i, 50 + i
        gsw.addParam(i, [goal & 0xFF, goal >> 8, speed & 0xFF, speed >> 8])
    assert gsw.txPacket() == COMM_SUCCESS
    assert port.rx == []
    for i in range(1, 19):
        assert bus.servo(i).get(sv.GOAL_POSITION) == 300 + 20 * i
        assert bus.servo(i).get(sv.MOVING_SPEED) == 50 + i


def test_reg_write_waits_for_action(bus, port):
    assert ph.regWriteTxRx(port, 4, sv.GOAL_POSITION, 2, [0x00, 0x02]) == (COMM_SUCCESS, 0)
    assert bus.servo(4).get(sv.GOAL_POSITION) == 512 and bus.servo(4).table[sv.REGISTERED] == 1
    ph.action(port, sv.BROADCAST_ID)
    assert bus.servo(4).get(sv.GOAL_POSITION) == 0x200


def test_errors_checksum_instruction_range(bus):
    replies = bus.receive_bytes(b"\xff\xff\x03\x04\x03\x19\x01\x00", 0.0, 1e6)   # bad checksum
    assert replies[0].data[4] == sv.ERR_CHECKSUM
    replies = bus.receive_bytes(instruction_packet(3, 0x55), 0.1, 1e6)
    assert replies[0].data[4] == sv.ERR_INSTRUCTION
    replies = bus.receive_bytes(instruction_packet(3, sv.WRITE, bytes([sv.PRESENT_POSITION, 1, 0])), 0.2, 1e6)
    assert replies[0].data[4] == sv.ERR_RANGE
    replies = bus.receive_bytes(instruction_packet(3, sv.WRITE, bytes([sv.GOAL_POSITION, 0x00, 0x04])), 0.3, 1e6)
    assert replies[0].data[4] == sv.ERR_RANGE and bus.servo(3).get(sv.GOAL_POSITION) == 512


def test_reply_timing_and_status_return_level(bus):
    pkt = instruction_packet(7, sv.PING)
    (r,) = bus.receive_bytes(pkt, 1.0, 1e6)
    assert r.start == pytest.approx(1.0 + len(pkt) * 11e-6 + 500e-6)
    bus.servo(7).table[sv.STATUS_RETURN_LEVEL] = 0
    assert bus.receive_bytes(instruction_packet(7, sv.READ, bytes([36, 2])), 1.1, 1e6) == []
    assert len(bus.receive_bytes(instruction_packet(7, sv.PING), 1.2, 1e6)) == 1
    assert bus.receive_bytes(instruction_packet(sv.BROADCAST_ID, sv.PING), 1.3, 1e6) == []


def test_inter_byte_gap_drops_partial_packet(bus):
    pkt = instruction_packet(7, sv.PING)
    assert bus.receive_bytes(pkt[:3], 0.0, 1e6) == []
    assert bus.receive_bytes(pkt[3:], 0.2, 1e6) == []       # 200 ms later: dropped
    assert len(bus.receive_bytes(pkt, 0.3, 1e6)) == 1


def test_servo_hears_only_its_baud(bus):
    s = bus.servo(9)
    s.table[sv.BAUD] = 34
    assert bus.receive_bytes(instruction_packet(9, sv.PING), 0.0, 1e6) == []
    (r,) = bus.receive_bytes(instruction_packet(9, sv.PING), 0.1, 57600)
    assert r.bps == pytest.approx(57142.857)


def test_fault_injection_silent_and_overload(bus, port):
    bus.servo(12).faults.silent = True
    assert ph.ping(port, 12)[1] == COMM_RX_TIMEOUT
    ph.write1ByteTxRx(port, 13, sv.TORQUE_ENABLE, 1)
    bus.servo(13).external_load = 1.2                  # beyond the torque limit
    _, res, err = ph.read2ByteTxRx(port, 13, sv.PRESENT_LOAD)
    assert err & sv.ERR_OVERLOAD
    assert ph.read1ByteTxRx(port, 13, sv.TORQUE_ENABLE)[0] == 0   # shutdown mask 0x24
    bus.servo(14).faults.error_bits = sv.ERR_OVERHEAT
    assert ph.ping(port, 14)[2] == sv.ERR_OVERHEAT


def test_factory_default_servo_at_57600(port):
    bus = VirtualBus([sv.dx117(1)])
    port = VirtualBusPort(bus, 57600)
    assert ph.ping(port, 1)[:2] == (117, COMM_SUCCESS)
    assert ph.write1ByteTxRx(port, 1, sv.ID, 7)[0] == COMM_SUCCESS
    assert ph.ping(port, 7)[0] == 117
    ph.factoryReset(port, 7)
    assert ph.ping(port, 1)[0] == 117


def test_steppers_run_with_the_servos(bus):
    seen = []
    bus.steppers.append(seen.append)
    bus.advance_to(0.25)
    bus.advance_to(0.5)
    assert seen == [0.25, 0.25]


def test_servos_holding_still_or_turning_steadily_still_see_every_change(bus, port):
    """Steps that cannot move a servo are skipped and a steady wheel's position is
    owed until read; none of that may hide a change to its table or environment."""
    wheel, joint = bus.servo(23), bus.servo(5)
    ph.write2ByteTxRx(port, 23, sv.MOVING_SPEED, 300)
    ph.write2ByteTxRx(port, 5, sv.GOAL_POSITION, 512)     # holding where it is
    p0, t0 = wheel.position, bus.now
    for k in range(1, 401):
        bus.advance_to(t0 + k * 0.005)
    units = 300 * 0.111 * 6 * 2.0 * 1024 / 300            # 0.111 rpm units -> deg/s -> units in 2 s
    assert (wheel.position - p0) % 1024 == pytest.approx(units % 1024, abs=1e-6)
    assert ph.read2ByteTxRx(port, 23, sv.PRESENT_POSITION)[0] == round(wheel.position) % 1024
    joint.table[sv.GOAL_POSITION:sv.GOAL_POSITION + 2] = (600).to_bytes(2, "little")   # poked
    bus.advance_to(bus.now + 0.005)
    assert joint.position > 512 and joint.speed > 0
    wheel.external_load = 1.2                             # beyond the torque limit
    bus.advance_to(bus.now + 0.005)
    assert not wheel.torque_enabled and wheel.speed == 0
    joint.position = 100.0                                # moved by hand
    bus.advance_to(bus.now + 0.005)
    assert 100.0 < joint.position < 600
