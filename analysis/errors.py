"""Errors a user can cause; each message names the file, key or variable and what was expected."""


class FleetcertError(Exception):
    """Base class of the errors reported to the user without a traceback."""


class MissionError(FleetcertError, ValueError):
    """A mission file is wrong; the message names file, key path, value and what was expected."""


class PathError(FleetcertError, ValueError):
    """A path definition cannot be built (too few points, zero length, a cusp, ...)."""


class FMUError(FleetcertError):
    """An FMU is unfit to use or failed while running; the message names FMU, function and time."""
