"""``mlg view``: the branch viewer (or the kinematic sweep) served on 127.0.0.1.

Branch files are drawn on the gear the job names, never on one a file names
(``viewer.branch_page.gear_for_branch_files``); without files the gear's unlock cases are traced
first.  The page is built by the viewer and served from this process until Ctrl-C (or at once
with ``block=False``); ``save`` also writes it, atomically.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import CliError
from ..interrupts import stop_signals
from .gear_source import GearSource, load_gear


@dataclass(frozen=True)
class SweepJob:
    """The kinematic sweep of theta_ov on meshcat's live viewer (angles in rad; ``theta_ov`` None
    = the stop angle)."""
    theta_ov: float | None
    sweep_to: float
    frames: int = 61
    fps: float = 20.0


@dataclass(frozen=True)
class ViewJob:
    """What to show: ``branches`` (branch file stems or their .json/.npz) on ``source``'s gear, or
    none (the unlock cases, traced), or the ``sweep``; served on ``port`` (0 = a free one)."""
    source: GearSource
    branches: tuple[str, ...] = ()
    port: int = 0
    save: str | None = None
    block: bool = True
    sweep: SweepJob | None = None


def run(job: ViewJob) -> None:
    if job.sweep is not None:
        _serve_sweep(job)
    else:
        _serve_branches(job)


def _serve_sweep(job: ViewJob) -> None:
    from ..viewer.live import serve_sweep
    loaded = load_gear(job.source)
    s = job.sweep
    with stop_signals():
        serve_sweep(loaded.gear, loaded.p, s.theta_ov, s.sweep_to, s.frames, s.fps, block=job.block)


def _serve_branches(job: ViewJob) -> None:
    from ..files import write_text
    from ..viewer import branch_page
    from ..viewer.live import serve_branches
    if job.branches:
        if job.source.overrides:
            raise CliError("--set applies when no BRANCH is given (the branch files fix their parameters)")
        gear, views = branch_page.gear_for_branch_files(job.branches, job.source.urdf,
                                                        job.source.xacro_args or None)
        title = "mlg-pin: " + ", ".join(v.id for v in views[:4]) + (" ..." if len(views) > 4 else "")
    else:
        from .. import paper
        from ..analysis.unlock import unlock_case
        loaded = load_gear(job.source)
        print(f"tracing the {len(paper.CASE_FORCES)} unlock cases ...", flush=True)
        views = branch_page.views_from_cases([unlock_case(loaded.gear, F, loaded.p) for F in paper.CASE_FORCES])
        gear, title = loaded.gear, "mlg-pin: the unlock cases"
    text = branch_page.build_branch_page(gear, views, None, title=title)
    if job.save:
        write_text(job.save, text)
        print(f"wrote {job.save}", flush=True)
    with stop_signals():
        serve_branches(text, block=job.block, port=job.port)
