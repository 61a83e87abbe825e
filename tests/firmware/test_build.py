"""The ATmega128 firmware builds warning-free within budget as a pure production
image, and the flash, fuse and EEPROM targets run exactly the avrdude commands
documented in firmware/README.md, with the fuse bytes of mk/firmware.mk."""
from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REQUIRED_CFLAGS = ["-mmcu=atmega128", "-DF_CPU=16000000UL", "-Os", "-std=c99", "-Wall", "-Wextra",
                   "-Werror", "-ffunction-sections", "-fdata-sections", "-MMD", "-MP",
                   "-ffixed-r2", "-ffixed-r3", "-ffixed-r4", "-ffixed-r5"]


def make(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(["make", "--no-print-directory", *args], cwd=ROOT, capture_output=True, text=True)
    if check and r.returncode:
        pytest.fail(f"make {' '.join(args)} failed:\n{r.stdout}\n{r.stderr}")
    return r


@pytest.fixture(scope="module")
def build(tmp_path_factory) -> tuple[Path, str]:
    """A from-scratch build in its own folder, so every source is compiled here."""
    out = tmp_path_factory.mktemp("fw")
    r = make("firmware", f"FW_BUILD={out}")
    return out, r.stdout + r.stderr


def objdump(*args: str) -> str:
    return subprocess.run(["avr-objdump", *args], check=True, capture_output=True, text=True).stdout


def test_builds_warning_free_with_the_required_flags(build):
    out, log = build
    assert "warning" not in log.lower()
    compiles = [shlex.split(line) for line in log.splitlines() if line.startswith("avr-gcc") and " -c " in line]
    sources = {c[c.index("-c") + 1] for c in compiles}
    expected = {str(p.relative_to(ROOT)) for d in ("firmware/core", "firmware/avr") for p in (ROOT / d).glob("*.c")}
    assert sources == expected
    for c in compiles:
        assert set(REQUIRED_CFLAGS) <= set(c)
    link = next(line for line in log.splitlines() if line.startswith("avr-gcc") and " -c " not in line)
    assert "--gc-sections" in link
    # no simulator artefact in the production build
    assert "mmcu" not in link.replace("-mmcu=atmega128", "") and all("simavr" not in " ".join(c) for c in compiles)
    assert (out / "helisnake.elf").is_file() and (out / "helisnake.hex").is_file()
    assert list((out / "obj").rglob("*.d")), "no dependency files"


def test_elf_has_no_simulator_section_and_hex_holds_only_flash(build):
    out, _ = build
    headers = objdump("-h", str(out / "helisnake.elf"))
    assert ".mmcu" not in headers
    sections = {line.split()[1] for line in headers.splitlines() if re.match(r"\s+\d+ \.", line)}
    assert sections <= {".text", ".data", ".bss", ".noinit", ".eeprom", ".comment", ".note.gnu.avr.deviceinfo"} \
        | {s for s in sections if s.startswith(".debug") or s.startswith(".stab")}
    text = int(re.search(r"\.text\s+([0-9a-f]+)", headers).group(1), 16)
    data = re.search(r"\.data\s+([0-9a-f]+)", headers)
    flash_bytes = text + (int(data.group(1), 16) if data else 0)

    base, top, total = 0, 0, 0
    for line in (out / "helisnake.hex").read_text().split():
        n, addr, kind = int(line[1:3], 16), int(line[3:7], 16), int(line[7:9], 16)
        if kind == 0:
            top = max(top, base + addr + n)
            total += n
        elif kind == 2:
            base = int(line[9:13], 16) << 4
        elif kind == 4:
            base = int(line[9:13], 16) << 16
    assert total == flash_bytes
    assert top <= 128 * 1024


def test_rs485_driver_released_only_by_the_txc_interrupt(build):
    """cbi PORTE, 2 (DE low) appears only at init, as the very first instruction
    of USART1_TX_vect (__vector_32), and in the bus abort at a missed deadline."""
    out, _ = build
    func, clears, sets, first = None, set(), set(), {}
    for line in objdump("-d", str(out / "helisnake.elf")).splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>.][^>]*)>:$", line)
        if m:
            func = m.group(1)
            continue
        if re.match(r"^\s+[0-9a-f]+:\t", line) and func not in first:
            first[func] = line.split("\t")[2:]
        if re.search(r"\tcbi\t0x03, 2\b", line):
            clears.add(func)
        elif re.search(r"\tsbi\t0x03, 2\b", line):
            sets.add(func)
    assert clears == {"pins_init", "__vector_32", "uart_bus_abort"}
    assert sets == {"uart_bus_send"}
    assert first["__vector_32"][:2] == ["cbi", "0x03, 2"]


def size_figures(text: str) -> dict[str, int]:
    figures = {}
    for key, label in (("flash", "flash"), ("sram", "static SRAM"), ("stack", "stack"), ("free", "SRAM free")):
        m = re.search(rf"^{label}\s+(\d+) B", text, re.M)
        assert m, f"no {label} line in:\n{text}"
        figures[key] = int(m.group(1))
    return figures


def test_size_within_budget(build):
    out, _ = build
    r = make("size", f"FW_BUILD={out}")
    f = size_figures(r.stdout)
    sizes = subprocess.run(["avr-size", "-A", str(out / "helisnake.elf")], check=True,
                           capture_output=True, text=True).stdout
    sec = {p[0]: int(p[1]) for p in (line.split() for line in sizes.splitlines()) if len(p) == 3 and p[1].isdigit()}
    assert f["flash"] == sec[".text"] + sec.get(".data", 0) <= 32 * 1024
    assert f["sram"] == sec.get(".data", 0) + sec[".bss"] + sec.get(".noinit", 0) <= 2 * 1024
    # main's own frame and one interrupt's register save are a floor for the worst case
    assert 40 < f["stack"] and f["sram"] + f["stack"] + f["free"] == 4096 and f["free"] > 0


def avrdude_lines(*args: str) -> list[list[str]]:
    r = make("-n", *args)
    return [shlex.split(line) for line in r.stdout.splitlines() if line.startswith("avrdude")]


def fuse_values() -> dict[str, int]:
    """LFUSE/HFUSE/EFUSE as make fuses writes them (the one place they live)."""
    (cmd,) = avrdude_lines("fuses", "PROGRAMMER=usbasp", "PORT=usb")
    fuse = {}
    for i, a in enumerate(cmd):
        if a == "-U":
            mem, op, val, fmt = cmd[i + 1].split(":")
            assert op == "w" and fmt == "m"
            fuse[mem] = int(val, 0)
    return fuse


def test_flash_verifies_the_fuses_then_writes_with_verification():
    lines = avrdude_lines("flash", "PROGRAMMER=usbasp", "PORT=/dev/ttyUSB0")
    assert lines == [
        "avrdude -p m128 -c usbasp -P /dev/ttyUSB0 -U lfuse:v:0x3F:m -U hfuse:v:0xC2:m -U efuse:v:0xFE:m".split(),
        # the bootloader and the signed application, then the lock bits (an ISP chip erase clears them)
        "avrdude -p m128 -c usbasp -P /dev/ttyUSB0 -U flash:w:firmware/build/helisnake-isp.hex:i -U lock:w:0xEF:m".split(),
    ]
    assert "-V" not in lines[1]  # avrdude verifies unless told -V


def test_bitclock_and_avrdude_flags_reach_every_command():
    """A factory chip on its 1 MHz RC needs a slow ISP clock; Arduino as ISP needs -b."""
    for target in ("flash", "fuses", "eeprom-reset"):
        lines = avrdude_lines(target, "PROGRAMMER=avrisp", "PORT=/dev/ttyACM0", "BITCLOCK=10",
                              "AVRDUDE_FLAGS=-b 19200")
        assert lines and all(c[:11] == ["avrdude", "-p", "m128", "-c", "avrisp", "-P", "/dev/ttyACM0",
                                         "-B", "10", "-b", "19200"] for c in lines)
    (plain,) = avrdude_lines("fuses", "PROGRAMMER=usbasp", "PORT=usb")
    assert "-B" not in plain and "-b" not in plain


def test_eeprom_reset_blanks_both_config_slots(tmp_path):
    (cmd,) = avrdude_lines("eeprom-reset", "PROGRAMMER=usbasp", "PORT=usb", f"FW_BUILD={tmp_path}")
    assert cmd == f"avrdude -p m128 -c usbasp -P usb -U eeprom:w:{tmp_path}/eeprom-blank.hex:i".split()
    make(f"{tmp_path}/eeprom-blank.hex", f"FW_BUILD={tmp_path}")
    data = bytearray()
    for line in (tmp_path / "eeprom-blank.hex").read_text().split():
        n, addr, kind = int(line[1:3], 16), int(line[3:7], 16), int(line[7:9], 16)
        if kind == 0:
            assert addr == len(data)
            data += bytes.fromhex(line[9:9 + 2 * n])
    slot = int(re.search(r"#define EE_SLOT_SIZE (\d+)u", (ROOT / "firmware/avr/eeprom_config.h").read_text())[1])
    assert data == b"\xff" * (2 * slot)


def test_fuse_tables_in_the_docs_are_the_makefile_values():
    fuse = fuse_values()
    docs = [p for p in (ROOT / "firmware" / "README.md", ROOT / "firmware" / "HARDWARE.md") if p.exists()]
    rows = 0
    for doc in docs:
        for name, val in re.findall(r"^\|\s*(lfuse|hfuse|efuse)\s*\|\s*(0x[0-9A-Fa-f]{2})\s*\|", doc.read_text(), re.M):
            assert int(val, 16) == fuse[name], f"{doc.name}: {name} {val} but make fuses writes 0x{fuse[name]:02X}"
            rows += 1
    assert rows >= 3


@pytest.mark.parametrize("target", ["flash", "fuses", "eeprom-reset"])
def test_programming_needs_programmer_and_port(target):
    r = make("-n", target, check=False)
    assert r.returncode != 0 and "PROGRAMMER is not set" in r.stderr
    r = make("-n", target, "PROGRAMMER=usbasp", check=False)
    assert r.returncode != 0 and "PORT is not set" in r.stderr


def test_fuses_select_16mhz_crystal_and_disable_m103c():
    (cmd,) = avrdude_lines("fuses", "PROGRAMMER=avrisp2", "PORT=usb")
    assert cmd[:7] == ["avrdude", "-p", "m128", "-c", "avrisp2", "-P", "usb"]
    fuse = fuse_values()
    lo, hi, ext = fuse["lfuse"], fuse["hfuse"], fuse["efuse"]
    programmed = lambda byte, bit: not (byte >> bit) & 1  # noqa: E731  (AVR fuses: 0 = programmed)
    assert lo & 0x0F == 0x0F                          # CKSEL3..0 = 1111: external crystal
    assert (lo >> 4) & 0x3 == 0x3                     # SUT = 11: 16K CK + 65 ms, slowly rising power
    assert programmed(lo, 6) and programmed(lo, 7)    # BODEN on, BODLEVEL 4.0 V
    assert programmed(hi, 4)                          # CKOPT: full-swing oscillator, needed above 8 MHz
    assert programmed(hi, 5)                          # SPIEN: ISP stays usable
    assert not programmed(hi, 6) and not programmed(hi, 7)  # JTAG and OCD off
    assert programmed(hi, 0)                          # BOOTRST on: reset into the serial bootloader
    assert (hi >> 1) & 0x3 == 0b01                    # BOOTSZ = 01: its 4 KB boot section at 0x1F000
    assert not programmed(ext, 1)                     # M103C off: ATmega128 mode
    assert programmed(ext, 0)                         # WDTON: watchdog always on


def test_vectors_and_the_chip_are_named_once():
    """Interrupt vector numbers only in the pin map (pins.h, from avr-libc's *_vect_num),
    and the chip given to the compiler in one make variable."""
    literal = re.compile(r"__vector_\d+|\b_VECTOR\(\d+\)")
    for src in sorted((ROOT / "firmware" / "avr").glob("*.[ch]")):
        if src.name != "pins.h":
            assert not literal.search(src.read_text()), f"{src.name} writes a vector number"
    pins = (ROOT / "firmware" / "avr" / "pins.h").read_text()
    assert not literal.search(pins)                       # even there, numbers come from <avr/io.h>
    mk = "".join(p.read_text() for p in sorted((ROOT / "mk").glob("*.mk")))
    assert mk.count("-mmcu=") == 1


def test_r2_to_r5_are_the_uart_handlers_alone(build):
    """The hand-written UART handlers keep SREG and Z in r2-r5 instead of pushing them
    (isr_asm.h): any other code naming one of them, library code included, would have
    them changed under it by every interrupt."""
    out, _ = build
    users, func = set(), None
    for line in objdump("-d", str(out / "helisnake.elf")).splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            func = m.group(1)
        elif re.search(r"\br[2-5]\b", line.split(";")[0].split("\t", 2)[-1]):
            users.add(func)
    handlers = uart_vectors()
    assert users == set(handlers.values())
    r = make("size", f"FW_BUILD={out}")
    assert f"r2-r5        only in {', '.join(sorted(users))}" in r.stdout


def uart_vectors() -> dict[str, str]:
    """The UART handlers' vector symbols, from avr-libc's *_vect_num (the numbers' home)."""
    io = Path("/usr/lib/avr/include/avr/iom128.h")
    if not io.exists():
        pytest.skip("avr-libc headers not installed")
    nums = dict(re.findall(r"#define (USART[01]_\w+)_vect_num\s+(\d+)", io.read_text()))
    return {name: f"__vector_{nums[name]}" for name in ("USART0_RX", "USART0_UDRE", "USART1_RX", "USART1_UDRE",
                                                         "USART1_TX")}


def test_the_uart_handlers_sit_on_the_uart_vectors(build):
    """The handlers placed through pins.h's names land on avr-libc's USART vector numbers."""
    out, _ = build
    symbols = set(re.findall(r"\b(__vector_\d+)$", objdump("-t", str(out / "helisnake.elf")), re.M))
    for name, vector in uart_vectors().items():
        assert vector in symbols, name
