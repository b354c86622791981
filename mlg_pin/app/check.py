"""``mlg check``: a gear edit checked in seconds, before any long run.

The driver loads the gear (a file that does not load is the first check's FAIL), runs the checks
of ``report.check`` and prints them; the first failure's cause is the one line ``CheckFailed``.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import GearError, one_line
from ..report.check import Check, CheckFailed, format_checks, run_checks
from .gear_source import GearSource, load_gear


@dataclass(frozen=True)
class CheckJob:
    source: GearSource


def run(job: CheckJob) -> list[Check]:
    """Every check of the job's gear, printed; raise CheckFailed with the first failure's cause."""
    try:
        loaded = load_gear(job.source)
    except GearError as exc:
        print(format_checks([Check("the gear loads", "FAIL", "-", one_line(exc))]), flush=True)
        raise CheckFailed(one_line(exc)) from None
    if loaded.values_read:                         # the values as read, in their units, first
        print(loaded.values_read, flush=True)
    checks = run_checks(loaded.gear, loaded.p, job.source.urdf, job.source.xacro_args or None)
    print(format_checks(checks), flush=True)
    first = next((c for c in checks if c.status == "FAIL"), None)
    if first is not None:
        raise CheckFailed(first.cause)
    return checks
