"""The lock spring's parameters (paper Sec. V.A-B, Table 2, Figs. 10-11).

- ``table2_cases``: the critical unlock force and angle for lock springs (stiffness, free length,
  lower attachment), by default the three of Table 2.
- ``hold_force_curve``: the unlock force that holds the lock links straight (theta_ov held at 0,
  zero retraction moment, the unlock force a state), continued in one spring parameter, with its
  limit points located.  Its default range (``hold_force_range``) is Fig. 11's, the paper's bounds
  of the parameter, when the gear's value lies inside them; otherwise a window of the same width
  centred on the gear's value (cut at the parameter's declared minimum), so that the curve always
  runs through the gear being analysed.

The spring's parameters are found by role (``model.roles.spring``: the paper's k, l_u, s_l).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import continuation as cont

from .. import paper
from ..errors import GearError, InputError
from ..model import checks
from .branches import trace_both_ways
from .folds import Cusp
from .problems import HeldOvercentre
from .cusp import critical_unlock


@dataclass
class HoldCurve:
    parameter: str
    values: np.ndarray          # the swept parameter, SI, increasing order
    unlock_force: np.ndarray    # N
    limit_points: list          # [(value, F_u)]
    branch: cont.Branch
    linear_fit: tuple | None    # (slope, intercept, R^2)

    def as_dict(self):
        return dict(parameter=self.parameter, values=self.values.tolist(), unlock_force_N=self.unlock_force.tolist(),
                    limit_points=[dict(value=v, unlock_force_N=f) for v, f in self.limit_points],
                    linear_fit=None if self.linear_fit is None else
                    dict(slope=self.linear_fit[0], intercept=self.linear_fit[1], r_squared=self.linear_fit[2]))


def _spring_names(model) -> tuple[str, str, str]:
    return tuple(r.name for r in model.roles.spring)


def table2_cases(model, p=None, cases=paper.TABLE2) -> list[tuple[tuple, Cusp]]:
    """Critical unlock force and angle for each spring (stiffness, free length, lower attachment),
    each cusp solve warm-started from the previous one's state."""
    names = _spring_names(model)
    out = []
    guess = None
    for spring in cases:
        values = dict(zip(names, spring))
        pc = model.parameter_vector(base=p, **values)
        cu = None
        if guess is not None:
            gp = guess[1].copy()
            for n, v in values.items():
                gp[model.param_index(n)] = v
            try:
                cu = critical_unlock(model, pc, guess=(guess[0], gp))
            except GearError:
                cu = None                 # the previous cusp is too far: start from a scan
        if cu is None:
            cu = critical_unlock(model, pc)
        guess = (cu.x, cu.p)
        out.append((tuple(spring), cu))
    return out


def hold_force_range(model, parameter: str, p) -> tuple[float, float]:
    """The default range (SI) of a lock-spring parameter's hold-force curve: the paper's bounds of
    it (Fig. 11) if the value in p lies inside them, else a window of the bounds' width centred on
    that value, raised to the parameter's declared minimum (``<mlg:parameter min>``) if it is
    below it."""
    names = _spring_names(model)
    if parameter not in names:
        raise InputError(f"hold_force_curve: give value_range for '{parameter}' (the paper bounds only "
                        f"the lock spring's {', '.join(names)})")
    lo, hi = paper.SPRING_BOUNDS[names.index(parameter)]
    v = float(p[model.param_index(parameter)])
    if lo <= v <= hi:
        return lo, hi
    w = hi - lo
    lo, hi = v - 0.5 * w, v + 0.5 * w
    minimum = model.description.parameters[parameter].minimum
    if minimum is not None and lo < minimum:
        lo, hi = minimum, max(hi, minimum + w)
    return lo, hi


def hold_force_curve(model, parameter: str, p=None, theta_ov: float = 0.0, value_range=None) -> HoldCurve:
    """The unlock force that holds theta_ov (default 0: lock links straight) at zero retraction
    moment, as ``parameter`` varies over ``value_range`` = (lo, hi), SI (default for a lock-spring
    parameter: ``hold_force_range``).  The curve is continued both ways from the gear's value of
    the parameter, or from the nearer end of the range if that value lies outside it.
    ``linear_fit`` (slope, intercept, R^2) is given where the curve has no limit point and at least
    three points that are not all at one force (R^2 is undefined otherwise)."""
    roles = model.roles
    theta_ov = checks.number(theta_ov, "hold_force_curve: theta_ov (rad)")
    p = model.parameter_vector(base=p, **{roles.retraction_moment.name: 0.0})
    ip = model.param_index(parameter)
    if value_range is None:
        value_range = hold_force_range(model, parameter, p)
    try:
        lo, hi = value_range
    except (TypeError, ValueError):
        raise InputError(f"hold_force_curve: value_range = {str(value_range)[:40]!r} must be (lo, hi)") from None
    lo = checks.number(lo, f"hold_force_curve: value_range low end of '{parameter}'")
    hi = checks.number(hi, f"hold_force_curve: value_range high end of '{parameter}'")
    if not lo < hi:
        raise InputError(f"hold_force_curve: value_range of '{parameter}' = ({lo:g}, {hi:g}) is empty: "
                         f"it needs low < high")
    p[ip] = min(max(p[ip], lo), hi)
    held = HeldOvercentre(model)
    x, pe = model.static_state(theta_ov, p, free=held.free)
    y0 = np.append(x, pe[held.ifree])
    prob = held.problem(y0, pe, theta_ov)
    br = trace_both_ways(prob, parameter, bounds={parameter: (lo, hi)}, ds=0.02, ds_max=0.08)
    v, f = br.param_values(parameter), br.observables[held.free]
    lps = [(float(sp.p[parameter]), float(sp.observables[held.free])) for sp in br.points("LP")]
    fit = None
    spread = float(((f - f.mean()) ** 2).sum()) if len(f) else 0.0
    if not lps and len(v) >= 3 and spread > 0.0 and np.ptp(v) > 0.0:
        A = np.vstack([v, np.ones_like(v)]).T
        coef, *_ = np.linalg.lstsq(A, f, rcond=None)
        res = f - A @ coef
        r2 = 1.0 - float(res @ res) / spread
        fit = (float(coef[0]), float(coef[1]), r2)
    return HoldCurve(parameter, v, f, lps, br, fit)
