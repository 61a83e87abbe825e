"""The results file: Parquet, one row per case, keyed by `key` (the case's parameters and the
code version). It is rewritten whole, atomically (a temporary file beside it, fsync, rename),
so at any moment, whatever stops the sweep (Ctrl-C, a killed worker, a full disk, a killed
sweep), the file on disk is a complete Parquet file with every row flushed so far."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from helisnake.cli.outputs import make_parent
from helisnake.errors import ConfigError

META = b"helisnake.sweep"  # the file's key-value metadata: which spec and code wrote it
FLUSH_EVERY = 1.0  # s: a finished row reaches the disk within this (and at every exit)


def read(path: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The rows and the metadata of a results file; ConfigError when it is not one."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such results file") from None
    except (OSError, pa.ArrowInvalid) as e:
        raise ConfigError(f"{path}: not a readable Parquet results file ({e})") from None
    meta = (table.schema.metadata or {}).get(META)
    if meta is None:
        raise ConfigError(f"{path}: a Parquet file, but not one `helisnake sweep` wrote")
    return table.to_pylist(), json.loads(meta)


class Results:
    """The rows of one sweep, flushed to `path` as they come."""

    def __init__(self, path: str | Path, meta: dict[str, Any], rows: list[dict[str, Any]] | None = None) -> None:
        self.path = Path(path)
        self.meta = meta
        self.rows: dict[str, dict[str, Any]] = {r["key"]: r for r in rows or []}
        self._flushed = 0.0
        self._dirty = True

    def __contains__(self, key: str) -> bool:
        return key in self.rows

    def add(self, row: dict[str, Any]) -> None:
        """Keep one finished row (a second row for the same key, from a retried task, replaces it)."""
        self.rows[row["key"]] = row
        self._dirty = True
        if time.monotonic() - self._flushed >= FLUSH_EVERY:
            self.flush()

    def flush(self) -> None:
        """Write every row; OSError (the file on disk is then the last complete one)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not self._dirty:
            return
        table = pa.Table.from_pylist(list(self.rows.values()))
        table = table.replace_schema_metadata({META: json.dumps(self.meta).encode()})
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as f:
                pq.write_table(table, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        finally:
            if tmp.exists():
                tmp.unlink()
        self._flushed = time.monotonic()
        self._dirty = False


def open_results(path: str | Path, meta: dict[str, Any], resume: bool) -> Results:
    """The results file, written once before any case runs (so an unwritable one is refused
    first); with `resume`, the rows already there, refused when another spec or another code
    version wrote them."""
    path = Path(path)
    rows: list[dict[str, Any]] = []
    if not resume and path.exists():
        raise ConfigError(f"-o {path} exists: give --resume to go on with it, or remove it to start over")
    if resume and path.exists():
        rows, old = read(path)
        if old.get("spec") != meta["spec"]:
            raise ConfigError(f"--resume {path}: written by another spec ({old.get('name')!r}, digest "
                              f"{old.get('spec')}; this one is {meta['name']!r}, {meta['spec']}); "
                              f"give another -o or run without --resume")
        if old.get("code") != meta["code"]:
            raise ConfigError(f"--resume {path}: written by helisnake {old.get('code')}, this is "
                              f"{meta['code']}; its rows would not be this code's: run without --resume")
    results = Results(path, meta, rows)
    make_parent("-o", path)
    try:
        results.flush()
    except OSError as e:
        raise ConfigError(f"cannot write -o {path}: {e.strerror or e}") from None
    return results
