"""The vocabulary of a branch: the labels of its special points and the codes of why it stopped.

Shared by the branch type (``branch``), its file format (``branch_io``, which validates both) and
the stepper that writes them (``pseudo_arclength``); it imports nothing of the package.
"""
from __future__ import annotations

import enum

__all__ = ["LABELS", "StopStatus"]

#: the special points' labels (AUTO's): what each one is
LABELS = {
    "EP": "end point",
    "LP": "limit point (fold)",
    "BP": "branch point",
    "UZ": "user event",
    "SC": "stability change",
    "CP": "cusp",
}


class StopStatus(str, enum.Enum):
    """Why a trace stopped: the machine-readable twin of ``Branch.stop_reason``.

    Control flow should test these codes; the reason text is for people.
    """

    BOUND = "bound"                                  # reached a parameter or observable bound
    MAX_STEPS = "max_steps"                          # took ``max_steps`` accepted steps
    SPECIAL_POINT = "special_point"                  # found the first point with a label in ``stop_at``
    CLOSED_LOOP = "closed_loop"                      # came back to the start point
    CORRECTOR_FAILED = "corrector_failed"            # the step shrank below ``ds_min`` (success=False)
    STARTED_OUT_OF_BOUNDS = "started_out_of_bounds"  # started on or outside a bound, moving out of it
    UNKNOWN = "unknown"                              # an old branch whose reason is not one of the above

    @classmethod
    def from_reason(cls, reason: str) -> "StopStatus":
        """The code of a stop reason written by this package (for version-1 files and for
        branches built without a status); ``UNKNOWN`` if the text is not recognised."""
        reason = reason or ""
        for prefix, status in (("reached max_steps", cls.MAX_STEPS), ("reached the first ", cls.SPECIAL_POINT),
                               ("closed loop", cls.CLOSED_LOOP), ("corrector failed", cls.CORRECTOR_FAILED),
                               ("started on or ", cls.STARTED_OUT_OF_BOUNDS)):
            if reason.startswith(prefix):
                return status
        if reason.startswith("reached ") and reason.endswith(" bound)"):
            return cls.BOUND
        return cls.UNKNOWN
