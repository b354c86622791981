"""The lock spring's parameters (paper Sec. V.A-B, Table 2, Figs. 10-11).

- ``table2_cases``: the critical unlock force and angle for lock springs (stiffness, free length,
  lower attachment), by default the three of Table 2.
- ``hold_force_curve``: the unlock force that holds the lock links straight (theta_ov held at 0,
  zero retraction moment, the unlock force a state), continued in one spring parameter, with its
  limit points located.

The spring's parameters are found by role (``model.roles.spring``: the paper's k, l_u, s_l).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import continuation as cont

from .. import paper
from ..errors import GearError
from .branches import trace_both_ways
from .folds import Cusp
from .problems import HeldOvercentre
from .unlock import critical_unlock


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


def hold_force_curve(model, parameter: str, p=None, theta_ov: float = 0.0, value_range=None) -> HoldCurve:
    """The unlock force that holds theta_ov (default 0: lock links straight) at zero retraction
    moment, as ``parameter`` varies over ``value_range`` (default for a lock-spring parameter:
    the paper's bounds of it)."""
    roles = model.roles
    p = model.parameter_vector(base=p, **{roles.retraction_moment.name: 0.0})
    if value_range is None:
        names = _spring_names(model)
        if parameter not in names:
            raise GearError(f"hold_force_curve: give value_range for '{parameter}' (the paper bounds only "
                            f"the lock spring's {', '.join(names)})")
        value_range = paper.SPRING_BOUNDS[names.index(parameter)]
    lo, hi = value_range
    held = HeldOvercentre(model)
    x, pe = model.static_state(theta_ov, p, free=held.free)
    y0 = np.append(x, pe[held.ifree])
    prob = held.problem(y0, pe, theta_ov)
    br = trace_both_ways(prob, parameter, bounds={parameter: (lo, hi)}, ds=0.02, ds_max=0.08)
    v, f = br.param_values(parameter), br.observables[held.free]
    lps = [(float(sp.p[parameter]), float(sp.observables[held.free])) for sp in br.points("LP")]
    fit = None
    if not lps:
        A = np.vstack([v, np.ones_like(v)]).T
        coef, *_ = np.linalg.lstsq(A, f, rcond=None)
        res = f - A @ coef
        r2 = 1.0 - float(res @ res) / float(((f - f.mean()) ** 2).sum())
        fit = (float(coef[0]), float(coef[1]), r2)
    return HoldCurve(parameter, v, f, lps, br, fit)
