"""``mlg trace``: continue the equilibrium in one parameter from a chosen state; write the branch.

The driver checks the output stem before any work, loads the gear once, resolves the bounds in
the file's units, runs ``analysis.trace.trace`` and writes the branch (``files.save_branch``: the
JSON + NPZ pair as one checksummed unit).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from .gear_source import GearSource, load_gear, parse_overrides


@dataclass(frozen=True)
class TraceJob:
    """A trace as asked for: angles in rad; ``lower``/``upper`` as written (None = the default
    bounds), since a bare number is in the unit the gear file declares for ``param``."""
    source: GearSource
    param: str
    theta_ov: float
    theta1_max: float
    free: str | None = None
    lower: str | None = None
    upper: str | None = None
    max_steps: int = 600
    one_way: bool = False
    model: str = "exact"             # "exact" | "paper"
    out: str | None = None           # the stem of OUT.json + OUT.npz
    lock: str | None = None          # a locked state: start at its end of the stroke


def run(job: TraceJob) -> None:
    """Trace the branch, write it (if ``job.out``) and print its summary."""
    from ..analysis.trace import summary, trace
    from ..files import check_output_stem, save_branch

    out = None if job.out is None else check_output_stem(job.out)      # before the work
    loaded = load_gear(job.source)
    gear, p = loaded.gear, loaded.p
    model = gear
    if job.model == "paper":
        from ..model import PaperModel
        model = PaperModel.load(job.source.urdf, xacro_args=job.source.xacro_args or None)
        p = model.parameter_vector(**parse_overrides(job.source.overrides, gear))
    gear.param_index(job.param)
    if job.free is not None and job.free not in model.affine_parameters:
        raise ParameterError(f"--free {job.free}: the balances are not linear in it; choose one of "
                             f"{', '.join(model.affine_parameters)}")
    lo, hi = (None if text is None else parse_overrides([f"{job.param}={text}"], gear)[job.param]
              for text in (job.lower, job.upper))
    if lo is not None and hi is not None and not lo < hi:
        raise ParameterError(f"--min must be below --max (got {lo:g} and {hi:g} in SI)")
    t = trace(model, job.param, job.theta_ov, p, free=job.free, bounds=(lo, hi), max_steps=job.max_steps,
              one_way=job.one_way, theta1_max=job.theta1_max, locked_state=job.lock)
    if out:
        save_branch(t.branch, out)
    print(summary(model, t))
    if out:
        print(f"wrote {out}.json and {out}.npz")
