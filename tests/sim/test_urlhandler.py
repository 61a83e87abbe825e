"""simavr:// through pyserial's own serial_for_url."""
import time

import pytest
import serial

import helisnake.urlhandler.register  # noqa: F401  (what `import helisnake` will do)
from helisnake.sim import servo as sv
from helisnake.sim.bus import instruction_packet


def test_registered_with_pyserial():
    assert "helisnake.urlhandler" in serial.protocol_handler_packages


def test_relay_round_trip_and_read_timeout(relay_elf):
    with serial.serial_for_url(f"simavr://{relay_elf}", baudrate=115200, timeout=0.5) as port:
        assert port.read(2) == b"R\x01"
        assert port.bus.servo(1).model == 117
        port.write(instruction_packet(1, sv.PING))
        reply = port.read(6)
        assert reply == sv.dx117(1, baud=1).status()
        port.timeout = 0.2
        t = time.monotonic()
        assert port.read(1) == b""
        assert 0.19 <= time.monotonic() - t < 1.0


def test_fast_mode_runs_ahead_of_the_wall_clock(relay_elf):
    with serial.serial_for_url(f"simavr://{relay_elf}?speed=fast", timeout=1) as port:
        port.read(2)
        time.sleep(0.2)
        with port.lock:
            assert port.board.time > 0.5


def test_factory_servos_option(relay_elf):
    with serial.serial_for_url(f"simavr://{relay_elf}?servos=factory", timeout=1) as port:
        assert [(s.id, s.table[sv.BAUD]) for s in port.bus.servos] == [(1, 34)]


@pytest.mark.parametrize("url", ["simavr://nonexistent.elf", "simavr://?speed=-1", "simavr://?bogus=1",
                                 "simavr://?servos=many"])
def test_bad_urls_are_precise_errors(url):
    with pytest.raises(serial.SerialException):
        serial.serial_for_url(url)
