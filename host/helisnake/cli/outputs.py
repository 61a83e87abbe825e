"""The files the commands write: the name the user gave, or a refusal.

Every output file's missing parent directories are created (`make_parent`): climb's and
descend's --record, --log, --summary-json and --capture, `export -o`, `sweep -o`, and the
PNGs of `plot` and `report` (`sweep report -o DIR` makes DIR).

matplotlib appends ".png" to a name without a suffix and picks the format from any
other suffix, so `-o DIR` wrote DIR.png and `-o r.txt` failed deep inside it. Here
a name must end in .png and must not be a directory; the file written is exactly the
one named."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from helisnake.errors import ConfigError


def make_parent(option: str, name: str | Path) -> None:
    """Create the missing parent directories of output `name`; one line when they cannot be."""
    parent = Path(name).parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"cannot write {option} {name}: cannot make its directory {parent}: "
                          f"{e.strerror or e}") from None


def png_output(name: str) -> Path:
    """The checked path of `-o NAME`; ConfigError in one line when it cannot be the PNG."""
    if not name:
        raise ConfigError("-o: empty file name; give one ending in .png")
    path = Path(name)
    if path.is_dir() or name.endswith(("/", "\\")):
        raise ConfigError(f"-o {name}: is a directory; give a file name ending in .png")
    if path.suffix.lower() != ".png":
        raise ConfigError(f"-o {name}: the image is a PNG; give a file name ending in .png")
    return path


def write_png(name: str, draw: Callable[[Path], object]) -> tuple[Path, object]:
    """Check `name`, create its parent directories and run `draw(path)`, which saves
    the PNG there; OSError becomes one line naming the file."""
    path = png_output(name)
    make_parent("-o", path)
    try:
        return path, draw(path)
    except OSError as e:
        raise ConfigError(f"cannot write {path}: {e.strerror or e}") from None
