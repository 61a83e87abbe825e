"""helisnake: host control stack for a wheeled snake robot that climbs poles in a helix.

SI units (metres, radians, seconds) at every public interface; the CLI converts
degrees and m/min at its edge.
"""

import helisnake.urlhandler.register  # noqa: F401  (sim:// and simavr:// for serial_for_url)
from helisnake.errors import (
    ConfigError,
    GeometryError,
    HelisnakeError,
    JointLimitError,
    ServoRangeError,
)

__all__ = [
    "ConfigError",
    "GeometryError",
    "HelisnakeError",
    "JointLimitError",
    "ServoRangeError",
]
__version__ = "0.1.0"
