"""Errors a user can cause; each message names the file, key or variable and what was expected."""

from __future__ import annotations


class FleetcertError(Exception):
    """Base class of the errors reported to the user without a traceback."""


class MissionError(FleetcertError, ValueError):
    """A mission file is wrong; the message names file, key path, value and what was expected.

    ``problems``: every problem found, one line each (one error reports them all).
    """

    problems: list[str]

    def __init__(self, *args: object) -> None:
        super().__init__(*args)
        self.problems = [str(args[0])] if args else []

    @classmethod
    def from_problems(cls, problems: list[str]) -> MissionError:
        """One error for all ``problems``: the problem itself when there is one, else a count
        followed by one line per problem."""
        if not problems:
            raise ValueError("MissionError.from_problems needs at least one problem")
        if len(problems) == 1:
            err = cls(problems[0])
        else:
            err = cls(f"{len(problems)} problems:\n" + "\n".join(problems))
        err.problems = list(problems)
        return err


class PathError(FleetcertError, ValueError):
    """A path definition cannot be built (too few points, zero length, a cusp, ...)."""


class FMUError(FleetcertError):
    """An FMU is unfit to use or failed while running; the message names FMU, function and time."""
