"""The lock spring's parameters (paper Sec. V.A-B, Table 2, Figs. 10-11).

- ``table2_cases``: the critical unlock force and angle for the three springs of Table 2.
- ``hold_force_curve``: the unlock force that holds the lock links straight (theta_ov held at 0,
  M_act = 0, F_u a state), continued in k, l_u or s_l, with its limit points located.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import continuation as cont

from .branches import join, settings
from .problems import HeldOvercentre
from .unlock import Cusp, critical_unlock

#: Table 2 of the paper: (k N/m, l_u m, s_l m)
TABLE2 = ((2000.0, 0.34, 0.05), (4000.0, 0.365, 0.10), (6000.0, 0.39, 0.15))
#: the paper's ranges of the design variables (Sec. V.C), also the ranges of Fig. 11
RANGES = {"k": (2000.0, 8000.0), "l_u": (0.2, 0.5), "s_l": (0.05, 0.4)}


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


def table2_cases(model, p=None, cases=TABLE2) -> list[tuple[tuple, Cusp]]:
    """Critical unlock force and angle for each (k, l_u, s_l), each cusp solve warm-started from
    the previous one's state."""
    out = []
    guess = None
    for k, l_u, s_l in cases:
        pc = model.parameter_vector(base=p, k=k, l_u=l_u, s_l=s_l)
        if guess is not None:
            gp = guess[1].copy()
            for n, v in (("k", k), ("l_u", l_u), ("s_l", s_l)):
                gp[model.param_index(n)] = v
            try:
                cu = critical_unlock(model, pc, guess=(guess[0], gp))
            except Exception:
                cu = critical_unlock(model, pc)
        else:
            cu = critical_unlock(model, pc)
        guess = (cu.x, cu.p)
        out.append(((k, l_u, s_l), cu))
    return out


def hold_force_curve(model, parameter: str, p=None, theta_ov: float = 0.0, value_range=None) -> HoldCurve:
    """F_u that holds theta_ov (default 0: lock links straight) at M_act = 0, as ``parameter``
    varies over ``value_range`` (default: the paper's bounds)."""
    p = model.parameter_vector(base=p, M_act=0.0)
    lo, hi = RANGES[parameter] if value_range is None else value_range
    held = HeldOvercentre(model, "F_u")
    x, pe = model.static_state(theta_ov, p, free="F_u")
    y0 = np.append(x, pe[model.param_index("F_u")])
    prob = held.problem(y0, pe, theta_ov)
    kw = dict(bounds={parameter: (lo, hi)}, ds=0.02, ds_max=0.08)
    fwd = cont.continuation(prob, parameter, settings(direction=1, **kw))
    back = cont.continuation(prob, parameter, settings(direction=-1, **kw))
    br = join(back, fwd)
    v, f = br.param_values(parameter), br.observables["F_u"]
    lps = [(float(sp.p[parameter]), float(sp.observables["F_u"])) for sp in br.points("LP")]
    fit = None
    if not lps:
        A = np.vstack([v, np.ones_like(v)]).T
        coef, *_ = np.linalg.lstsq(A, f, rcond=None)
        res = f - A @ coef
        r2 = 1.0 - float(res @ res) / float(((f - f.mean()) ** 2).sum())
        fit = (float(coef[0]), float(coef[1]), r2)
    return HoldCurve(parameter, v, f, lps, br, fit)


