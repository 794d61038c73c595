"""What became of a simulated candidate: one enumeration for every simulator and report."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Status"]


class Status(IntEnum):
    """A candidate's outcome in a replay or a closed-loop run (stored as int8 arrays).

    Larger is worse when statuses of several logs are combined (``np.maximum``), except
    ``STOPPED``, which is not a failure: its errors are lower bounds (see
    :func:`pamid.sim.replay.replay`'s ``stop``).
    """

    OK = 0  #: simulated to the end
    INVALID = 1  #: physically invalid parameters, never simulated
    UNSTABLE = 2  #: the state went non-finite or non-physical, or the control law could not act
    STOPPED = 3  #: stopped early: its error already exceeded the caller's limit

    @property
    def label(self) -> str:
        """Lower-case name for reports (``"ok"``, ``"invalid"``, ...)."""
        return self.name.lower()
