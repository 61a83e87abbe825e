"""The host's link to the bridge. `BridgeClient` is the public API; beneath it,
`transport` moves frames, `timing` says how long to wait for a reply, `telemetry`
turns TELEMETRY/STATUS into SI values, and `errors` names what can go wrong."""

import serial

from helisnake.link.client import BridgeClient, BridgeConfig, DxlStatus, Identity
from helisnake.link.errors import (BridgeNack, BridgeReset, HandshakeRefused, LinkError, LinkGarbled,
                                   LinkLost, ServoNoReply)
from helisnake.link.telemetry import BridgeStatus, RangeReading, ServoState

__all__ = [
    "BridgeClient", "BridgeConfig", "BridgeNack", "BridgeReset", "BridgeStatus", "DxlStatus",
    "HandshakeRefused", "Identity", "LinkError", "LinkGarbled", "LinkLost", "RangeReading", "ServoNoReply", "ServoState",
]

# pyserial's own extension point: serial_for_url("sim://...") imports
# helisnake.sim.urlhandler.protocol_sim on first use. The link names the package and never
# imports it, so nothing here loads the simulator.
if "helisnake.sim.urlhandler" not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append("helisnake.sim.urlhandler")
