"""Shared helpers: a BridgeClient on the in-process simulated board (sim://)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from helisnake.link import BridgeClient


@pytest.fixture
def open_sim() -> Iterator:
    opened: list[BridgeClient] = []

    def make(query: str = "configured=1", **kw) -> BridgeClient:
        client = BridgeClient.open(f"sim://?{query}" if query else "sim://", **kw)
        opened.append(client)
        return client

    yield make
    for c in opened:
        c.close()
