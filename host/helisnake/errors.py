"""Exception hierarchy shared by every part of helisnake.

The CLI turns any HelisnakeError into a one-line message, so each message must
stand alone: say what was wrong, with the offending value and the limit.
"""


class HelisnakeError(Exception):
    """Base class for every error helisnake raises on purpose."""


class ConfigError(HelisnakeError):
    """A robot description or a command-line value is malformed or out of range."""


class GeometryError(HelisnakeError):
    """The requested helix cannot be built (bad radius, pitch, link length...)."""


class JointLimitError(HelisnakeError):
    """A planned joint angle lies outside the joint's limits."""


class ServoRangeError(HelisnakeError):
    """A value cannot be encoded in a servo register without clipping."""
