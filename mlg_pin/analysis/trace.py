"""Continue the equilibrium in any parameter from a chosen state (``mlg trace``).

``trace`` checks the request before any continuation: the start state must balance (with the
free parameter solved), the parameter must enter the equilibrium there (else the branch cannot
move), the start must lie inside the bounds, and the numbers must be within what double
precision can balance.  Bounds not given are chosen from the model (``default_bounds``).
``summary`` prints the result with units (angles in degrees, everything else SI).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import continuation as cont

from .. import units
from ..errors import ConvergenceError, GearError, ParameterError
from ..model import checks
from . import locks
from .branches import DEG, THETA_OV_LIMIT, settings, trace_both_ways
from .problems import OVERCENTRE, RETRACTION, equilibrium_problem, parameter_scale

#: lower end of the strut-angle window of a trace (rad): a little below the gear down (theta1 = 0)
THETA1_MIN = -1 * DEG
#: default upper end of the strut-angle window (rad).  Not a limit of the model: the retraction
#: ends at the up-lock (``theta1_retracted``, 60 deg on the bundled gear); a trace goes 20 deg past
#: it to show where the branch heads, and stops there (``mlg trace --theta1-max``).
THETA1_MAX = 80 * DEG
#: default bounds of the traced parameter: the start value +- this many times its size, the
#: larger of |start| and |the file's value| (the typical magnitude of its unit,
#: ``problems.UNIT_SCALE``, where both are below a thousandth of it: a zero start), clipped to the
#: minimum (and maximum) the gear file declares for it
DEFAULT_SPAN = 10.0
#: an input this many times above its unit's typical magnitude is named as the cause when the
#: start state cannot be balanced in double precision
_HUGE = 1e6


@dataclass
class Trace:
    """A traced branch and what it was traced with (SI, rad)."""
    branch: cont.Branch
    param: str
    free: str
    theta_ov: float
    start: float                     # the parameter's value at the start state
    bounds: tuple[float, float]
    bounds_from: str                 # how the bounds were chosen, in words
    observable_bounds: dict
    bounds_given: tuple[bool, bool]  # (lower, upper) given by the caller, not by default


def default_free(model, param: str) -> str:
    """The parameter solved at the start: ``param`` itself if the balances are affine in it,
    else the retraction moment."""
    return param if param in model.affine_parameters else model.roles.retraction_moment.name


def _unit(model, name: str) -> str:
    return model.description.parameters[name].si_unit


def _show(model, name: str, value: float) -> str:
    return units.show_si(value, _unit(model, name))


def default_bounds(model, param: str, start: float) -> tuple[tuple[float, float], str]:
    """Bounds of ``param`` when none are given: start +- DEFAULT_SPAN * max(|start|, |file value|)
    (or * the typical magnitude of its unit if both are below a thousandth of it), clipped to the
    file's declared min (and max, if the description has one).  Returns ((lo, hi), how they were
    chosen)."""
    decl = model.description.parameters[param]
    typical = parameter_scale(model, param)
    size = max(abs(start), abs(decl.value))
    if size >= 1e-3 * typical:
        how = f"start +- {DEFAULT_SPAN:g} x max(|start|, |file value| = {_show(model, param, abs(decl.value))})"
    else:
        size = typical
        how = f"start +- {DEFAULT_SPAN:g} x {_show(model, param, typical)} (start and file value ~0)"
    half = DEFAULT_SPAN * size
    lo, hi = start - half, start + half
    mn, mx = decl.minimum, getattr(decl, "maximum", None)
    if mn is not None and lo < mn:
        lo, how = mn, how + ", clipped to the declared minimum"
    if mx is not None and hi > mx:
        hi, how = mx, how + ", clipped to the declared maximum"
    return (lo, hi), how


def _largest_input(model, p: np.ndarray, free: str) -> tuple[float, str]:
    """The input parameter (not ``free``: it is solved) furthest above its unit's typical
    magnitude: (ratio, 'name = value unit')."""
    ratios = [0.0 if n == free else abs(v) / parameter_scale(model, n) for n, v in zip(model.param_names, p)]
    i = int(np.argmax(ratios))
    name = model.param_names[i]
    return ratios[i], f"{name} = {_show(model, name, p[i])}"


def _too_large(model, p, free, theta_ov, detail: str) -> GearError:
    _, what = _largest_input(model, p, free)
    return ConvergenceError(f"the equilibrium at theta_ov = {math.degrees(theta_ov):.6g} deg cannot be "
                            f"balanced in double precision ({detail}); the largest input is {what}: "
                            f"reduce it")


def _start_state(model, param, theta_ov, p, free, seed=None):
    """static_state (assembled from ``seed``: a locked state's end of the stroke, else the zero
    pose) with a numerical blow-up reported as its cause (an input too large)."""
    ratio, _ = _largest_input(model, p, free)
    model.assemble(theta_ov, seed=seed)        # geometry first: a state that does not close says so itself
    try:
        with np.errstate(over="ignore", invalid="ignore"):    # overflow shows up as inf below
            x0, p0 = model.static_state(theta_ov, p, free=free, seed=seed)
    except ParameterError:
        raise
    except GearError as exc:
        if ratio >= _HUGE:       # the loads overflow or swamp the balance's rounding
            raise _too_large(model, p, free, theta_ov, "the force balance overflows") from None
        raise exc
    if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(p0))):
        raise _too_large(model, p, free, theta_ov, "the internal forces are not finite")
    return x0, p0


def trace(model, param: str, theta_ov: float, p: np.ndarray, free: str | None = None,
          bounds: tuple[float | None, float | None] = (None, None), max_steps: int = 600,
          one_way: bool = False, theta1_max: float = THETA1_MAX, locked_state: str | None = None) -> Trace:
    """The branch in ``param`` through the equilibrium at theta_ov (rad) with ``free`` solved so
    that the mechanism balances there; within ``bounds`` (SI; None = ``default_bounds``), theta1
    in [THETA1_MIN, theta1_max] (rad) and |theta_ov| <= THETA_OV_LIMIT, both ways unless
    ``one_way``.  ``locked_state``: the start is at that locked state's end of the stroke
    (``analysis.locks``: on a gear with a lock at each end each theta_ov has one assembly per end);
    None: assembled from the zero pose."""
    i = model.param_index(param)
    # the gear at the start's geometry; a geometric param's dF/dp exact (``differentiating``)
    model = model.at(checks.parameters(model, p, "trace: p")).differentiating([param])
    free = default_free(model, param) if free is None else free
    if not math.isfinite(theta_ov):
        raise ParameterError(f"theta_ov = {theta_ov} is not a finite angle")
    if not (math.isfinite(theta1_max) and theta1_max > THETA1_MIN):
        raise ParameterError(f"theta1_max = {math.degrees(theta1_max):g} deg must be above "
                             f"{math.degrees(THETA1_MIN):g} deg")
    seed = None if locked_state is None else locks.locked_configuration(model, p, locked_state)
    x0, p0 = _start_state(model, param, theta_ov, p, free, seed)
    if abs(theta_ov) > THETA_OV_LIMIT:        # closes, but the trace would stop at once
        raise ParameterError(f"theta_ov = {math.degrees(theta_ov):g} deg is outside the traced range "
                             f"+-{math.degrees(THETA_OV_LIMIT):g} deg")
    # A parameter the equations do not depend on at the start (dF/dparam == 0 exactly: e.g. the
    # stop angle, or an attachment of a zero force) would give a branch that never moves: the
    # continuation would walk max_steps in it along one state.
    F0, _, Jp = model.residual_and_jacobian(x0, p0)
    if not np.any(Jp[:, i]):
        raise ParameterError(f"'{param}' does not enter the equilibrium at the start state (the "
                             f"derivative of the balances in it is zero there): a trace in it would "
                             f"not move; choose a parameter the balances depend on")
    start = float(p0[i])
    lo, hi = bounds
    given = (lo is not None, hi is not None)
    (dlo, dhi), how = default_bounds(model, param, start)
    if lo is None and hi is None:
        bounds_from = f"default: {how}"
    elif lo is None or hi is None:
        bounds_from = f"{'--max' if lo is None else '--min'} given, the other by default: {how}"
    else:
        bounds_from = "given"
    lo = dlo if lo is None else lo
    hi = dhi if hi is None else hi
    if not lo < hi:
        raise ParameterError(f"the bounds of {param} are empty: [{_show(model, param, lo)}, "
                             f"{_show(model, param, hi)}]")
    if not lo <= start <= hi:
        raise ParameterError(f"the start state (theta_ov = {math.degrees(theta_ov):.6g} deg) has {param} = "
                             f"{_show(model, param, start)}, outside its bounds [{_show(model, param, lo)}, "
                             f"{_show(model, param, hi)}] ({bounds_from}); choose another --theta-ov "
                             f"or --free, or give --min/--max")
    theta1 = model.retraction_angle(x0)
    if not THETA1_MIN <= theta1 <= theta1_max:
        raise ParameterError(f"the start state has theta1 = {math.degrees(theta1):.6g} deg, outside the "
                             f"strut-angle window [{math.degrees(THETA1_MIN):g}, "
                             f"{math.degrees(theta1_max):g}] deg")
    obs_bounds = {OVERCENTRE: (-THETA_OV_LIMIT, THETA_OV_LIMIT), RETRACTION: (THETA1_MIN, theta1_max)}
    prob = equilibrium_problem(model, x0, p0)
    kw = dict(bounds={param: (lo, hi)}, max_steps=max_steps, observable_bounds=obs_bounds)
    try:
        if one_way:
            br = cont.continuation(prob, param, settings(direction=1, **kw))
        else:
            br = trace_both_ways(prob, param, **kw)
    except cont.ConvergenceError:
        # The start is the exact solution of the (linear) balance; if its residual is already
        # above Newton's tolerance, rounding, i.e. the size of the numbers, is why it failed.
        tol = settings().newton_tol
        r0 = float(np.max(np.abs(F0)))
        if not r0 <= tol:
            raise _too_large(model, p0, free, theta_ov, f"the residual of the exact balance is {r0:.2g}, "
                             f"above the continuation's tolerance {tol:g}") from None
        raise
    # Continuation solves the kept equations only; every point handed back must also satisfy the
    # ones a planar closure drops (the out-of-plane gap), or the branch is not the gear's.
    if getattr(model, "check_solution", None) is not None:
        for k in range(len(br)):
            model.at(br.p[k]).check_solution(br.x[k], f"point {k} of the traced branch ({param} = "
                                                       f"{_show(model, param, br.p[k, i])})")
    # the branch file carries the SI unit of every number, and what it was traced from
    br.units = {**{n: _unit(model, n) for n in model.param_names}, OVERCENTRE: "rad", RETRACTION: "rad"}
    traced = dict(param=param, free=free, theta_ov_start_rad=float(theta_ov), bounds_SI=[float(lo), float(hi)])
    if locked_state is not None:
        traced["locked_state"] = locked_state
    br.metadata = {**model.provenance(p), "traced": traced}
    return Trace(br, param, free, theta_ov, start, (lo, hi), bounds_from, obs_bounds, given)


# ----------------------------------------------------------------------------- printing
def _state(model, param: str, pvals, obs) -> str:
    """'M_act = 3101.9 N*m  theta_ov = 77.2 deg  theta1 = 2.13 deg'."""
    parts = [f"{param} = {_show(model, param, pvals[param])}"]
    parts += [f"{k} = {units.show_si(float(v), 'rad')}" for k, v in obs.items()]
    return "  ".join(parts)


def _end(model, t: Trace, j: int, status) -> str:
    """Why the branch ends at point j, with the values there (and which bound it reached)."""
    br = t.branch
    pv = {t.param: float(br.param_values(t.param)[j])}
    obs = {k: float(v[j]) for k, v in br.observables.items()}
    status = getattr(status, "value", status)
    why = {"bound": "reached a bound", "max_steps": "reached --max-steps",
           "corrector_failed": "the corrector failed (the step shrank below its minimum)",
           "closed_loop": "closed loop (back at the start)", "special_point": "stopped at a special point",
           "started_out_of_bounds": "started on a bound, moving out of it"}.get(status, str(status))
    if status == "bound":
        # which bound: the one the end point sits on (the stepper locates the crossing)
        best = None
        for name, (blo, bhi) in [(t.param, t.bounds), *t.observable_bounds.items()]:
            v = pv[name] if name == t.param else obs.get(name)
            if v is None:
                continue
            scale = parameter_scale(model, name) if name == t.param else DEG
            for b, side in ((blo, "lower"), (bhi, "upper")):
                d = abs(v - b) / scale
                if best is None or d < best[0]:
                    best = (d, name, b, side)
        if best is not None:
            _, name, b, side = best
            shown = _show(model, name, b) if name == t.param else units.show_si(b, "rad")
            given = t.bounds_given[side == "upper"]
            opt = "--min" if side == "lower" else "--max"
            flag = {RETRACTION: " (--theta1-max)" if side == "upper" else "",
                    t.param: f" ({opt})" if given else " (default)"}.get(name, "")
            why = f"reached the {side} bound {name} = {shown}{flag}"
    return f"{why}: {_state(model, t.param, pv, obs)}"


def summary(model, t: Trace) -> str:
    """The traced branch as text, every number with its unit (angles in deg, the rest SI)."""
    br = t.branch
    lo, hi = t.bounds
    th_lo, th_hi = t.observable_bounds[RETRACTION]
    ov = t.observable_bounds[OVERCENTRE][1]
    lock = (br.metadata or {}).get("traced", {}).get("locked_state")
    lines = [f"branch of {t.param}, {len(br)} points, from the equilibrium at "
             f"theta_ov = {units.show_si(t.theta_ov, 'rad')} with {t.free} solved"
             + (f", at the end of the stroke of the locked state {lock}" if lock else ""),
             f" start: {t.param} = {_show(model, t.param, t.start)}",
             f" bounds: {t.param} in [{_show(model, t.param, lo)}, {_show(model, t.param, hi)}] ({t.bounds_from}); "
             f"theta1 in [{units.show_si(th_lo, 'rad')}, {units.show_si(th_hi, 'rad')}]; "
             f"|theta_ov| <= {units.show_si(ov, 'rad')}"]
    if br.backward_status is not None:
        lines.append(f" end left with {t.param} decreasing: {_end(model, t, 0, br.backward_status)}")
        lines.append(f" end left with {t.param} increasing: {_end(model, t, len(br) - 1, br.status)}")
    else:
        lines.append(f" end: {_end(model, t, len(br) - 1, br.status)}")
    sps = [sp for sp in br.special_points if sp.label != "EP"]
    if sps:
        lines.append(" special points:")
        for k, sp in enumerate(sps, 1):
            nm = f" {sp.name}" if sp.name else ""
            loc = "" if sp.located else "  (not located)"
            lines.append(f"  #{k} {sp.label}{nm} at {_state(model, t.param, sp.p, sp.observables)}{loc}")
    else:
        lines.append(" no special points")
    lines.append(f" evaluations: {br.n_residual_evals} residual, {br.n_jacobian_evals} Jacobian; "
                 f"steps: {br.n_steps} accepted, {br.n_failed_steps} rejected")
    return "\n".join(lines)
