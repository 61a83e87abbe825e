import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).parent
SIMAVR_INCLUDE = "/usr/include/simavr/avr"


@pytest.fixture(scope="session")
def relay_elf(tmp_path_factory) -> Path:
    """The interrupt-driven relay fixture firmware, built by avr-gcc for this run."""
    out = tmp_path_factory.mktemp("fixture") / "relay.elf"
    subprocess.run(
        ["avr-gcc", "-mmcu=atmega128", "-DF_CPU=16000000UL", "-Os", "-std=c99", "-Wall", "-Wextra",
         "-Werror", "-DSIMAVR_SECTION", f"-I{SIMAVR_INCLUDE}",
         "-Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000",
         "-o", str(out), str(HERE / "fixtures" / "relay.c")],
        check=True)
    return out
