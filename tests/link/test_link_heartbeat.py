"""The host's traffic on a quiet link (docs/mutation.md: the gate's survivors): HEARTBEATs a
fifth of the watchdog apart, a GET_STATUS probe only when the bridge has been silent."""

import numpy as np
import pytest

from helisnake.protocol import codec


@pytest.mark.parametrize("watchdog", [1.0, 2.0])
def test_a_quiet_host_feeds_a_long_watchdog_a_fifth_of_it_apart(open_sim, watchdog):
    """A host that only sleeps sends a HEARTBEAT once the link has been quiet for a fifth of
    the watchdog: 0.2 s apart at 1 s, 0.4 s at 2 s; not more often (each is a frame on a
    line the telemetry shares)."""
    sent = []
    link = open_sim(capture=lambda t, way, wire: sent.append(t) if way == "tx" else None)
    link.configure(watchdog=watchdog)
    start = len(sent)
    link.sleep(4.0)
    gaps = np.diff(sent[start:])
    assert np.median(gaps) == pytest.approx(watchdog / 5, abs=0.01)


def test_a_quiet_bridge_is_probed_once_per_link_timeout_and_fed_heartbeats_between(open_sim):
    """A bridge that says nothing for link_timeout (0.5 s) is asked GET_STATUS once; between
    the probes the host only feeds the watchdog: over 2 s at the bridge's 250 ms watchdog
    about four probes among twenty-odd HEARTBEATs, never a probe per poll."""
    sent = []
    link = open_sim(capture=lambda t, way, wire: sent.append((t, wire)) if way == "tx" else None)
    start = len(sent)
    link.sleep(2.0)
    names = [f.message().name for _, wire in sent[start:] for f in codec.FrameDecoder().feed(wire)]
    assert link.link_timeout == 0.5
    assert 3 <= names.count("GET_STATUS") <= 5
    assert names.count("HEARTBEAT") >= 15
    assert set(names) == {"GET_STATUS", "HEARTBEAT"}
