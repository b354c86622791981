"""Continuation problems built from a model (``mlg_pin.model.protocol.Model``).

``equilibrium_problem`` wraps F(x; p) = 0 with theta_ov and theta1 as observables and the reduced
stiffness as stability; ``HeldOvercentre`` holds theta_ov and frees one force parameter (paper
Sec. V.B).  Nothing here knows which model it has or what its parameters are called.
"""
from __future__ import annotations

import numpy as np

import continuation as cont

from ..model import statics

#: typical magnitude of a parameter by its SI unit, for the arclength norm
UNIT_SCALE = {"N*m": 1.0e4, "N": 1.0e3, "N/m": 1.0e3, "m": 0.1, "rad": 0.1}


def parameter_scale(model, name: str) -> float:
    """Typical magnitude of a parameter (SI), from its unit (the file's: a geometric variant's
    description makes its parameters when first read, ~15 us a sample)."""
    return UNIT_SCALE.get(model.root_description.parameters[name].si_unit, 1.0)


class _Memo:
    """One-entry cache of (F, dF/dx, dF/dp): continuation asks for F, Jx, Jp and the stiffness at
    the same point in turn, and each costs a full evaluation of the model."""

    def __init__(self, model):
        self.model = model
        self.key = None
        self.val = None

    def __call__(self, x, p):
        key = (x.tobytes(), p.tobytes())
        if key != self.key:
            self.val = self.model.residual_and_jacobian(x, p)
            self.key = key
        return self.val

    def residual(self, x, p):
        """F at (x, p): the cached evaluation's if it is of this point (the same numbers: the model
        computes F alike with or without the Jacobians), else the model's residual alone."""
        if self.key is not None and self.key == (x.tobytes(), p.tobytes()):
            return self.val[0].copy()
        return self.model.residual(x, p)


#: the names of the equilibrium problem's observables on every branch (rad): the over-centre
#: angle (``model.overcentre_angle``) and the strut angle theta1 (``model.retraction_angle``).
#: The analyses read a branch by these, never by the strings
OVERCENTRE = "theta_ov"
RETRACTION = "theta1"


def equilibrium_problem(model, x0: np.ndarray, p: np.ndarray) -> cont.Problem:
    """F(x; p) = 0 of the model, with theta_ov and theta1 recorded (rad) and the reduced
    stiffness as the stability function."""
    memo = _Memo(model)
    return cont.Problem(
        memo.residual, x0, dict(zip(model.param_names, map(float, p))),
        jac_x=lambda x, p: memo(x, p)[1],
        jac_p=lambda x, p: memo(x, p)[2],
        observables={OVERCENTRE: lambda x, p: model.overcentre_angle(x),
                     RETRACTION: lambda x, p: model.retraction_angle(x)},
        stability=lambda x, p: statics.reduced_stiffness(model, x, p, jac=memo(x, p)[1:]),
        x_scale=model.state_scale(),
        p_scale={n: parameter_scale(model, n) for n in model.param_names},
    )


class HeldOvercentre:
    """The equilibrium with theta_ov held at a value and one force parameter freed (paper Sec. V.B:
    "using theta_ov as a fixed parameter and setting F_u as the state variable").

    State y = (x, value of ``free``, default the unlock force); equations F(x; p with free = y[-1])
    = 0 and theta_ov(x) = theta_ov_held.  The held angle becomes a parameter named
    ``theta_ov_held``.
    """

    def __init__(self, model, free: str | None = None):
        self.model = model
        self.free = model.roles.unlock_force.name if free is None else free
        self.ifree = model.param_index(self.free)
        self.names = list(model.param_names) + ["theta_ov_held"]
        self._memo = _Memo(model)

    def _split(self, y, p):
        pm = np.array(p[:-1], float)
        pm[self.ifree] = y[-1]
        return y[:-1], pm

    def residual(self, y, p):
        x, pm = self._split(y, p)
        return np.append(self.model.residual(x, pm), self.model.overcentre_angle(x) - p[-1])

    def _jac(self, y, p):
        x, pm = self._split(y, p)
        _, Jx, Jp = self._memo(x, pm)
        n = x.size
        row = np.zeros(n)
        g = self.model.overcentre_gradient()     # theta_ov is linear in the configuration
        row[: g.size] = g
        Jy = np.zeros((n + 1, n + 1))
        Jy[:n, :n] = Jx
        Jy[:n, n] = Jp[:, self.ifree]
        Jy[n, :n] = row
        Jq = np.zeros((n + 1, len(self.names)))
        Jq[:n, :-1] = Jp
        Jq[:n, self.ifree] = 0.0                 # the free parameter is a state now
        Jq[n, -1] = -1.0
        return Jy, Jq

    def problem(self, y0: np.ndarray, p: np.ndarray, theta_ov_held: float) -> cont.Problem:
        p0 = dict(zip(self.names, list(map(float, p)) + [float(theta_ov_held)]))
        m = self.model
        scale = np.append(m.state_scale(), parameter_scale(m, self.free))
        p_scale = {n: parameter_scale(m, n) for n in m.param_names}
        p_scale["theta_ov_held"] = 1.0
        return cont.Problem(
            self.residual, y0, p0,
            jac_x=lambda y, q: self._jac(y, q)[0], jac_p=lambda y, q: self._jac(y, q)[1],
            observables={self.free: lambda y, q: float(y[-1]),
                         RETRACTION: lambda y, q: m.retraction_angle(y[:-1])},
            x_scale=scale, p_scale=p_scale,
        )
