"""Continue the equilibrium in any parameter from a chosen state (``mlg trace``)."""
from __future__ import annotations

import math

import numpy as np

import continuation as cont

from ..errors import ParameterError
from .branches import DEG, THETA_OV_LIMIT, settings, trace_both_ways
from .problems import equilibrium_problem

#: the strut-angle window of a trace (rad): a little below the gear down, up to 80 deg
THETA1_WINDOW = (-1 * DEG, 80 * DEG)


def default_free(model, param: str) -> str:
    """The parameter solved at the start: ``param`` itself if the balances are affine in it,
    else the retraction moment."""
    return param if param in model.affine_parameters else model.roles.retraction_moment.name


def trace(model, param: str, theta_ov: float, p: np.ndarray, free: str | None = None,
          bounds: tuple[float, float] = (-math.inf, math.inf), max_steps: int = 600,
          one_way: bool = False) -> cont.Branch:
    """The branch in ``param`` through the equilibrium at theta_ov (rad) with ``free`` solved so
    that the mechanism balances there; within ``bounds`` (SI), both ways unless ``one_way``."""
    model.param_index(param)
    free = default_free(model, param) if free is None else free
    x0, p0 = model.static_state(theta_ov, p, free=free)
    lo, hi = bounds
    start = p0[model.param_index(param)]
    if not lo <= start <= hi:
        raise ParameterError(f"the start state has {param} = {start:.6g} (SI), outside its bounds "
                             f"[{lo:g}, {hi:g}]")
    prob = equilibrium_problem(model, x0, p0)
    kw = dict(bounds={param: (lo, hi)}, max_steps=max_steps,
              observable_bounds={"theta_ov": (-THETA_OV_LIMIT, THETA_OV_LIMIT), "theta1": THETA1_WINDOW})
    if one_way:
        return cont.continuation(prob, param, settings(direction=1, **kw))
    return trace_both_ways(prob, param, **kw)
