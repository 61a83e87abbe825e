"""What a UART receiving at one line rate makes of bytes sent at another.

A real receiver at the wrong baud does not see the sent bytes with an error
flag: it sees other bytes, some with framing errors, some not at all. This
samples the 8N1 waveform of the sent bytes the way a UART does (start-bit edge,
then mid-bit samples at its own rate), so a servo at the wrong baud answers a
bridge with garbage, as on the real bus.
"""
from __future__ import annotations

import bisect


def resample(sent: list[tuple[float, int]], tx_bps: float, rx_bps: float) -> list[tuple[float, int, bool]]:
    """sent: (start time s, byte) at tx_bps. Returns (start time, byte, framing error)."""
    # low intervals of the line (idle is high)
    lows: list[tuple[float, float]] = []
    for t0, byte in sent:
        bits = [0] + [(byte >> i) & 1 for i in range(8)] + [1]
        for k, bit in enumerate(bits):
            if bit:
                continue
            a, b = t0 + k / tx_bps, t0 + (k + 1) / tx_bps
            if lows and abs(lows[-1][1] - a) < 1e-12:
                lows[-1] = (lows[-1][0], b)
            else:
                lows.append((a, b))
    starts = [a for a, _ in lows]

    def level(t: float) -> int:
        i = bisect.bisect_right(starts, t) - 1
        return 0 if i >= 0 and lows[i][0] <= t < lows[i][1] else 1

    out: list[tuple[float, int, bool]] = []
    cursor = float("-inf")
    for a, _ in lows:
        if a < cursor:
            continue
        edge = a
        if level(edge + 0.5 / rx_bps):           # start bit must still be low mid-bit
            continue
        value = sum(level(edge + (k + 1.5) / rx_bps) << k for k in range(8))
        stop_ok = level(edge + 9.5 / rx_bps) == 1
        out.append((edge, value, not stop_ok))
        cursor = edge + 9.5 / rx_bps
        if not stop_ok:                           # wait for the line to go high again
            i = bisect.bisect_right(starts, cursor) - 1
            if i >= 0 and lows[i][1] > cursor:
                cursor = lows[i][1]
    return out
