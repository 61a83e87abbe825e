"""The CRC-16 table in firmware/core/crc16.c against the bitwise definition of
CRC-16/CCITT-FALSE (poly 0x1021, MSB first), written out here, and the AVR
build's copy of it: in flash, 256-aligned (the LPM step in crc16.h takes the
index as the address's low byte), with the same bytes as the source."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ELF = ROOT / "firmware" / "build" / "helisnake.elf"


def bitwise(i: int) -> int:
    c = i << 8
    for _ in range(8):
        c = ((c << 1) ^ 0x1021) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
    return c


def source_table() -> list[int]:
    text = (ROOT / "firmware" / "core" / "crc16.c").read_text()
    body = text[text.index("hs_crc16_table[512]"):]
    body = body[body.index("{") + 1:body.index("}")]
    return [int(x, 16) for x in re.findall(r"0x([0-9A-Fa-f]{2})", body)]


def test_the_table_is_the_polynomial_split_into_high_and_low_bytes():
    t = source_table()
    assert len(t) == 512
    assert t[:256] == [bitwise(i) >> 8 for i in range(256)]
    assert t[256:] == [bitwise(i) & 0xFF for i in range(256)]


def test_the_avr_table_is_in_flash_256_aligned_with_the_same_bytes(tmp_path):
    nm = subprocess.run(["avr-nm", "-S", str(ELF)], check=True, capture_output=True, text=True).stdout
    (line,) = [ln for ln in nm.splitlines() if ln.endswith(" hs_crc16_table")]
    addr, size, kind, _ = line.split()
    assert kind in "Tt" and int(size, 16) == 512 and int(addr, 16) % 256 == 0   # .text: flash, not SRAM
    out = tmp_path / "flash.bin"
    subprocess.run(["avr-objcopy", "-O", "binary", "-j", ".text", str(ELF), str(out)], check=True)
    a = int(addr, 16)
    assert list(out.read_bytes()[a:a + 512]) == source_table()
