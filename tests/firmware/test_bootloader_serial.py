"""The serial bootloader end to end: real avrdude 7.1 through a pseudo-terminal to the
bootloader running under simavr (firmware/sim/boot_harness.c), with the real application.

The board's flash and EEPROM live in files, so stopping the harness is a power cut. Which
version runs is read from HELLO; what is in flash is compared with avr-objcopy's own reading
of the image (an independent Intel HEX parser)."""
from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from helisnake.cli import firmware_image as fi
from helisnake.cli import main as cli_main
from helisnake.link import BridgeClient
from helisnake.link.errors import LinkLost
from helisnake.protocol import spec

ROOT = Path(__file__).resolve().parents[2]
HARNESS = ROOT / "build" / "boot-harness"
ISP_HEX = ROOT / "firmware" / "build" / "helisnake-isp.hex"
NEW_PATCH = spec.FW_VERSION_PATCH + 7
SPEC_VERSION = (spec.FW_VERSION_MAJOR, spec.FW_VERSION_MINOR, spec.FW_VERSION_PATCH)
NEW_VERSION = (spec.FW_VERSION_MAJOR, spec.FW_VERSION_MINOR, NEW_PATCH)
AVRDUDE = ["avrdude", "-p", "m128", "-c", "stk500v2", "-b", str(spec.HOST_BAUD_DEFAULT)]


def make(*args: str) -> None:
    r = subprocess.run(["make", "--no-print-directory", *args], cwd=ROOT, capture_output=True, text=True)
    if r.returncode:
        pytest.fail(f"make {' '.join(args)} failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")


def objcopy_binary(hex_path: Path, out: Path) -> bytes:
    """The image as avr-objcopy reads it, from address 0 (gaps 0xFF)."""
    subprocess.run(["avr-objcopy", "-I", "ihex", "-O", "binary", "--gap-fill", "0xFF", str(hex_path), str(out)],
                   check=True)
    return out.read_bytes()


@pytest.fixture(scope="module")
def images(tmp_path_factory) -> dict[str, Path]:
    """The ISP image (bootloader + this tree's application) and a new application that
    differs in the patch level HELLO reports."""
    make("boot", "boot-harness")
    new = tmp_path_factory.mktemp("fw-new")
    make("firmware", f"FW_BUILD={new}", f"FW_VERSION_PATCH={NEW_PATCH}")
    return {"isp": ISP_HEX, "new": new / "helisnake-signed.hex"}


class Board:
    """The harness process: flash and EEPROM in files, UART0 on the pty `tty`."""

    def __init__(self, folder: Path, isp_hex: Path) -> None:
        self.folder = folder
        self.flash = folder / "flash.bin"
        self.eeprom = folder / "eeprom.bin"
        self.tty = str(folder / "tty")
        image = objcopy_binary(isp_hex, folder / "isp.bin")
        self.flash.write_bytes(image + b"\xff" * (0x20000 - len(image)))
        self.eeprom.write_bytes(b"\xff" * 4096)
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.log = open(self.folder / "harness.log", "a")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen([str(HARNESS), str(self.flash), str(self.eeprom), self.tty],
                                     stdout=subprocess.PIPE, stderr=self.log, text=True)
        line = self.proc.stdout.readline()
        assert line.startswith("ready"), f"harness did not start: {line!r} {self.log_text()}"

    def log_text(self) -> str:
        return (self.folder / "harness.log").read_text()

    def stop(self) -> None:
        """A power cut: the harness writes flash and EEPROM back and exits."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGTERM)
        assert self.proc.wait(timeout=10) == 0, self.log_text()
        self.proc = None
        self.log.close()

    def flash_bytes(self) -> bytes:
        return self.flash.read_bytes()


@pytest.fixture
def board(tmp_path, images):
    b = Board(tmp_path, images["isp"])
    b.start()
    yield b
    if b.proc is not None:
        b.proc.kill()
        b.proc.wait()


def hello(tty: str) -> tuple[int, int, int] | None:
    """The version HELLO reports, or None when no application answers."""
    try:
        with BridgeClient.open(tty) as c:
            return c.identity.fw_version
    except LinkLost:
        return None


def enter_bootloader(tty: str) -> None:
    with BridgeClient.open(tty) as c:
        c.hold()
        c.enter_bootloader()
    time.sleep(0.1)


def bootloader_answers(tty: str) -> bool:
    """avrdude signs on and reads the ATmega128's signature (1E 97 02)."""
    r = subprocess.run([*AVRDUDE, "-P", tty, "-U", "signature:r:-:h"], capture_output=True, text=True, timeout=60)
    return r.returncode == 0 and "0x1e,0x97,0x2" in r.stdout


def app_start_s(log: str) -> float:
    """Simulated seconds from the last reset to the application's first instruction."""
    reset = [float(t) for t in re.findall(r"^reset \d+ at ([\d.]+) s", log, re.M)][-1]
    start = [float(t) for t in re.findall(r"^application at ([\d.]+) s", log, re.M)][-1]
    return start - reset


def pin_reset(board) -> None:
    """The reset pin pulled (boot_harness.c: SRAM kept, MCUCSR EXTRF), and the
    bootloader's decision made."""
    before = board.log_text().count("reset ")
    board.proc.send_signal(signal.SIGUSR1)
    deadline = time.monotonic() + 10
    while board.log_text().count("reset ") == before:
        assert time.monotonic() < deadline, board.log_text()
        time.sleep(0.02)
    time.sleep(0.2)                                  # 200 ms at the harness's real-time pace


def test_a_reset_that_keeps_sram_skips_the_check_this_image_passed(board):
    """SPEC.md Session 1: after a power-on the bootloader checks the
    application's CRC (1.4 us a byte) before it starts it; after a reset-pin
    (or watchdog, brown-out) reset the checked word in SRAM (boot_layout.h)
    stands for the check, so the application, and with it the boot STATUS and
    the boot stop, starts at once (within 0.5 ms) and answers."""
    length = fi.check(ROOT / "firmware" / "build" / "helisnake-signed.hex").length
    assert hello(board.tty) == SPEC_VERSION
    assert app_start_s(board.log_text()) > 1.0e-6 * length      # the power-on ran the whole check
    pin_reset(board)
    log = board.log_text()
    assert log.count("application at") == 2, log
    assert app_start_s(log) < 0.0005, log
    assert hello(board.tty) == SPEC_VERSION


def test_the_cli_writes_verifies_and_boots_a_new_application(board, images, tmp_path, capsys):
    assert hello(board.tty) == SPEC_VERSION
    # the CRC check delays every start (and the boot wheel stop): 1.5 us a byte is 24 cycles
    length = fi.check(ROOT / "firmware" / "build" / "helisnake-signed.hex").length
    assert 0 < app_start_s(board.log_text()) < 1.5e-6 * length + 0.002
    rc = cli_main(["firmware", "update", "--port", board.tty, "--image", str(images["new"])])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "written and verified" in out.out
    assert f"HELLO reports firmware {'.'.join(map(str, NEW_VERSION))}" in out.out
    assert hello(board.tty) == NEW_VERSION
    # in flash: the new image byte for byte, and the record after it
    new = objcopy_binary(images["new"], tmp_path / "new.bin")
    board.stop()
    flash = board.flash_bytes()
    app = fi.check(images["new"])
    assert flash[:app.length] == new[:app.length]
    assert flash[fi.APP_RECORD:fi.APP_RECORD + 8] == new[fi.APP_RECORD:fi.APP_RECORD + 8]
    # after the power cut it boots the new application again
    board.start()
    assert hello(board.tty) == NEW_VERSION


def test_an_upload_cut_halfway_never_runs_and_the_bootloader_keeps_answering(board, images, tmp_path):
    enter_bootloader(board.tty)
    dude = subprocess.Popen([*AVRDUDE, "-P", board.tty, "-U", f"flash:w:{images['new']}:i"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen = b""
    while seen.count(b"#") < 20 or b"Writing" not in seen:    # 20 of 50 marks: 40 % written
        c = dude.stderr.read(1)
        assert c, f"avrdude ended before the cut: {seen.decode(errors='replace')}"
        seen += c if b"Writing" in seen or c != b"#" else b""
    dude.kill()
    dude.wait()

    assert hello(board.tty) is None                  # no application answers
    assert bootloader_answers(board.tty)             # and avrdude, once done, resets it: it stays
    pin_reset(board)                                 # a reset that keeps SRAM: the check still runs
    assert hello(board.tty) is None
    assert bootloader_answers(board.tty)
    board.stop()                                     # power cut
    flash = board.flash_bytes()
    new = objcopy_binary(images["new"], tmp_path / "new.bin")
    assert flash[:256] == new[:256]                  # the cut came after the first pages...
    assert flash[fi.APP_RECORD:fi.APP_RECORD + 8] == b"\xff" * 8  # ...and before the record
    old = objcopy_binary(images["isp"], tmp_path / "isp.bin")
    assert flash[:fi.APP_MAX] != old[:fi.APP_MAX]    # neither the old image...
    board.start()
    assert hello(board.tty) is None                  # ...nor the half one runs after power-up
    assert bootloader_answers(board.tty)
    # and the update finishes from there
    assert cli_main(["firmware", "update", "--port", board.tty, "--image", str(images["new"])]) == 0, board.log_text()
    assert hello(board.tty) == NEW_VERSION


def test_enter_bootloader_is_refused_while_a_wheel_turns(board):
    with BridgeClient.open(board.tty) as c:
        c.drive(0.5)
        with pytest.raises(Exception, match="MOVING"):
            c.enter_bootloader()
        c.hold()
    assert hello(board.tty) == SPEC_VERSION          # still the application


def defines(path: Path) -> dict[str, int]:
    text = path.read_text()
    return {m[1]: int(m[2], 0) for m in re.finditer(r"#define (HS_\w+) (0x[0-9A-Fa-f]+|\d+)u?L?U?L?\b", text)}


def test_the_layout_has_one_meaning_in_c_make_and_python():
    c = defines(ROOT / "firmware" / "boot" / "boot_layout.h")
    assert (c["HS_BOOT_START"], c["HS_BOOT_SIZE"], c["HS_FLASH_PAGE"]) == (fi.BOOT_START, fi.BOOT_SIZE, fi.FLASH_PAGE)
    assert (c["HS_APP_RECORD"], c["HS_APP_MAGIC"], c["HS_BOOT_ID_ADDR"]) == (fi.APP_RECORD, fi.APP_MAGIC, fi.BOOT_ID_ADDR)
    assert re.search(r'#define HS_BOOT_ID "(\w+)"', (ROOT / "firmware/boot/boot_layout.h").read_text())[1].encode() == fi.BOOT_ID
    assert fi.BOOT_START + fi.BOOT_SIZE == 0x20000                       # the top of the 128 KB flash
    mk = (ROOT / "mk" / "firmware_boot.mk").read_text() + (ROOT / "mk" / "firmware.mk").read_text()
    assert int(re.search(r"^BOOT_START := (0x\w+)", mk, re.M)[1], 16) == fi.BOOT_START
    assert int(re.search(r"^BOOT_ID_ADDR := (0x\w+)", mk, re.M)[1], 16) == fi.BOOT_ID_ADDR
    stacks = {int(s, 16) - 0x800000 for s in re.findall(r"--defsym=__stack=(0x\w+)", mk)}
    assert stacks == {c["HS_STACK_TOP"]} and c["HS_STACK_TOP"] < c["HS_BOOT_REQUEST_ADDR"]
    # BOOTSZ in the high fuse names the same boot section: 00 8 KB, 01 4 KB, 10 2 KB, 11 1 KB
    hfuse = int(re.search(r"^HFUSE := (0x\w+)", mk, re.M)[1], 16)
    assert 8192 >> ((hfuse >> 1) & 3) == fi.BOOT_SIZE and not hfuse & 1   # and BOOTRST programmed
    lock = int(re.search(r"^LOCK := (0x\w+)", mk, re.M)[1], 16)
    assert (lock >> 4) & 3 == 0b10                                       # BLB1 mode 2: no SPM into boot


def test_the_images_fit_their_sections(images):
    boot = fi.read_hex(ROOT / "firmware" / "build" / "boot" / "boot.hex")
    assert min(boot) == fi.BOOT_START and max(boot) < fi.BOOT_START + fi.BOOT_SIZE
    assert bytes(boot[fi.BOOT_ID_ADDR + i] for i in range(8)) == fi.BOOT_ID
    r = subprocess.run(["make", "--no-print-directory", "size"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = re.search(r"bootloader: +(\d+) bytes \+ 8 id of the 4096-byte boot section", r.stdout)
    assert m and int(m[1]) == sum(1 for a in boot if a < fi.BOOT_ID_ADDR)
    assert re.search(r"application: +\d+ bytes of its 32768 budget", r.stdout)


def test_an_image_the_bootloader_would_refuse_is_refused_first(images, tmp_path, capsys):
    good = fi.read_hex(images["new"])
    unsigned = tmp_path / "unsigned.hex"
    fi.write_hex(unsigned, {a: b for a, b in good.items() if a < fi.APP_RECORD})
    corrupt = tmp_path / "corrupt.hex"
    fi.write_hex(corrupt, {**good, 0x100: good[0x100] ^ 0x01})
    isp = images["isp"]
    for path, why in ((unsigned, "no application record"), (corrupt, "does not match its record"),
                      (isp, "in the boot section")):
        with pytest.raises(fi.ImageError, match=why):
            fi.check(path)
        rc = cli_main(["firmware", "update", "--port", "/nonexistent", "--image", str(path)])
        err = capsys.readouterr().err
        assert rc == 1 and why in err and len(err.strip().splitlines()) == 1
    # the CRC is CRC-16/CCITT-FALSE: its check value over "123456789" is 0x29B1
    assert fi.crc16(b"123456789") == 0x29B1


def test_the_bootloader_refuses_to_write_its_own_section(board, images, tmp_path):
    """simavr ignores lock bits, so this is the bootloader's own check (the lock bits,
    BLB1 mode 2, add the hardware's on a real chip)."""
    boot = fi.read_hex(ROOT / "firmware" / "build" / "boot" / "boot.hex")
    hostile = tmp_path / "hostile.hex"
    fi.write_hex(hostile, {fi.BOOT_START + i: 0x00 for i in range(fi.FLASH_PAGE)})
    before = board.flash_bytes()[fi.BOOT_START:]
    enter_bootloader(board.tty)
    r = subprocess.run([*AVRDUDE, "-D", "-P", board.tty, "-U", f"flash:w:{hostile}:i"],
                       capture_output=True, text=True, timeout=120)
    # every page and byte write is refused; avrdude 7.1 says so, yet exits 0 and reports
    # the page verified: the flash file below is what counts
    assert "write command failed" in r.stderr
    assert bootloader_answers(board.tty)
    board.stop()
    after = board.flash_bytes()[fi.BOOT_START:]
    assert after == before and all(after[a - fi.BOOT_START] == v for a, v in boot.items())


def test_the_cli_says_in_one_line_when_a_bridge_has_no_bootloader(images, capsys):
    # sim://'s HAL has no bootloader (tests/link/test_bootloader.py)
    rc = cli_main(["firmware", "update", "--port", "sim://", "--image", str(images["new"])])
    err = capsys.readouterr().err
    assert rc == 1 and "has no bootloader" in err and "make flash" in err
    assert len(err.strip().splitlines()) == 1


def test_make_flash_serial_runs_the_update_and_needs_a_port():
    r = subprocess.run(["make", "--no-print-directory", "-n", "flash-serial", "PORT=/dev/ttyUSB0"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert re.search(r"helisnake firmware update --port /dev/ttyUSB0 --image \S*helisnake-signed.hex "
                     rf"--baud {spec.HOST_BAUD_DEFAULT}", r.stdout)
    r = subprocess.run(["make", "--no-print-directory", "flash-serial"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode != 0 and "PORT is not set" in r.stderr
