"""The vocabulary of the analyses: folds, cusps, the pieces of the equilibrium curve, the regions.

Every analysis (unlock cases, the cycle, the dynamics cross-check, the viewer, the 1-DOF sweep)
reports its folds as ``Fold`` and its cusps as ``Cusp``, and names regions from ``REGIONS``.
``fold_search`` is the one search for folds along theta_ov at fixed parameters.

Pieces: the gear has one degree of freedom and theta_ov is a global coordinate of it.  The
equilibrium retraction moment M_act(theta_ov) diverges where the side-stay is straight
(|theta_ov| = theta_s, the structural angle) and at theta_ov = 0, which splits the curve into
``below`` (theta_ov < -theta_s), ``locked`` (|theta_ov| < theta_s: the gear held down) and
``above`` (theta_ov > theta_s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import continuation as cont

from ..errors import GearError
from .problems import OVERCENTRE, RETRACTION


#: the paper's five unlock regions (Fig. 8), from the most to the least unlocked
REGIONS = ("above_unlocked", "above_incomplete", "locked", "below_incomplete", "below_unlocked")


def piece_of(theta_ov: float, theta_s: float) -> str:
    """The piece of the equilibrium curve that holds theta_ov (rad), theta_s the structural angle."""
    if theta_ov > theta_s:
        return "above"
    if theta_ov < -theta_s:
        return "below"
    return "locked"


def _rad(v: float) -> str:
    return f"{v:.6g} rad ({math.degrees(v):.4g} deg)"


def labelled_repr(obj, fields: dict[str, str]) -> str:
    """``Type(name=value unit, ...)`` for the result types: every number with its unit (SI; angles
    in rad with degrees beside), the arrays left out (they are in ``x``, ``p``)."""
    parts = []
    for name, unit in fields.items():
        v = getattr(obj, name)
        if isinstance(v, (float, int)) and not isinstance(v, bool) and unit:
            parts.append(f"{name}={_rad(v)}" if unit == "rad" else f"{name}={v:.6g} {unit}")
        else:
            parts.append(f"{name}={v!r}")
    return f"{type(obj).__name__}({', '.join(parts)})"


class MissingSensitivity(KeyError, GearError):
    """A sensitivity asked for that the result does not hold (a KeyError, and the package's error:
    one line saying why, naming ``gear.differentiating`` for a geometric parameter)."""

    def __str__(self):
        return str(self.args[0]) if self.args else ""


class Sensitivities(dict):
    """d(result)/d(parameter), by parameter name (per SI unit of the parameter: N per m, rad per
    N/m...).  A name it lacks says why, naming the cure: a geometric parameter's column of dF/dp
    is computed only for a model made with ``gear.differentiating([...])``."""

    def __init__(self, values=(), geometric=(), what: str = "sensitivity"):
        super().__init__(values)
        self.geometric = tuple(geometric)
        self.what = what

    def __missing__(self, name):
        if name in self.geometric:
            raise MissingSensitivity(
                f"no {self.what} for the geometric parameter '{name}': its column of dF/dp is computed only "
                f"when asked for: critical_unlock(gear.differentiating([{name!r}]), p)")
        raise MissingSensitivity(f"no {self.what} for '{name}': the result depends on "
                                 f"{', '.join(self) or 'no parameter'}"
                                 f"{' (geometric ones need gear.differentiating([...]))' if self.geometric else ''}")


@dataclass(frozen=True)
class Fold:
    """A fold (limit point) of the equilibria in the retraction moment at a fixed unlock force,
    or, for a fold of the unlock curve, in the unlock force at a fixed moment.

    ``kind``: "max" or "min" of the folding parameter along increasing theta_ov (a rising moment
    snaps past a "max").  ``stable_below``: the stable equilibria are those just below theta_ov
    (the stiffness changes from + to - as theta_ov rises through the fold), None if not known.
    SI: N*m, N, rad (``str()`` and ``repr()`` say so; ``as_dict`` puts the unit in each key)."""
    retraction_moment: float        # M_act at the fold, N*m
    unlock_force: float             # F_u, N
    theta_ov: float                 # over-centre angle, rad
    theta1: float                   # strut angle, rad
    piece: str = ""
    kind: str = ""
    stable_below: bool | None = None
    x: np.ndarray | None = field(default=None, repr=False, compare=False)
    p: np.ndarray | None = field(default=None, repr=False, compare=False)

    def as_dict(self) -> dict:
        d = dict(retraction_moment_Nm=self.retraction_moment, overcentre_angle_deg=math.degrees(self.theta_ov),
                 theta1_deg=math.degrees(self.theta1), piece=self.piece)
        d.update(unlock_force_N=self.unlock_force, kind=self.kind)
        return d

    def __repr__(self) -> str:
        return labelled_repr(self, dict(retraction_moment="N*m", unlock_force="N", theta_ov="rad", theta1="rad",
                                        piece="", kind="", stable_below=""))

    def __str__(self) -> str:
        return (f"fold ({self.kind or '?'}, {self.piece or '?'} piece) at M_act = {self.retraction_moment / 1e3:.4f} kN*m, "
                f"F_u = {self.unlock_force / 1e3:.4f} kN: theta_ov = {math.degrees(self.theta_ov):.3f} deg, "
                f"theta1 = {math.degrees(self.theta1):.3f} deg")


@dataclass(frozen=True)
class Cusp:
    """The cusp of the fold locus (Fig. 9): two folds merge, the critical unlock force.

    ``sensitivity``: d F_uc / d q (N per SI unit of q) and ``angle_sensitivity``: d theta_ov,c / d q
    (rad per SI unit of q) for every other parameter q the equilibrium depends on (implicit-function
    theorem on the cusp's defining system; empty where the cusp came from the sweep); a geometric
    parameter is among them for a model made with ``gear.differentiating([...])``, and asking for
    one that is not says so.  SI throughout, angles in rad (``str()``/``repr()`` label them).  ``shape``: "smooth", or
    "corner" where a kink of a formulation makes the locus' extremum non-smooth (sweep only)."""
    critical_unlock_force: float                 # N
    critical_unlock_angle: float                 # rad: theta_ov at the cusp
    retraction_moment: float                     # N*m
    side: str = "above"
    x: np.ndarray | None = field(default=None, repr=False, compare=False)
    p: np.ndarray | None = field(default=None, repr=False, compare=False)
    sensitivity: dict = field(default_factory=dict)
    angle_sensitivity: dict = field(default_factory=dict)
    iterations: int = -1
    evaluations: int = -1                        # model evaluations spent (residual + Jacobian)
    shape: str = "smooth"
    diagnostics: dict = field(default_factory=dict, repr=False, compare=False)
    locked_state: str = ""                       # the locked state it unlocks (``analysis.locks``), if said

    def __repr__(self) -> str:
        return labelled_repr(self, dict(critical_unlock_force="N", critical_unlock_angle="rad",
                                        retraction_moment="N*m", side="", shape="", iterations="",
                                        evaluations="")) [:-1] + f", sensitivity={{{len(self.sensitivity)} parameters}})"

    def __str__(self) -> str:
        return (f"cusp ({self.side}): critical unlock force {self.critical_unlock_force / 1e3:.4f} kN at "
                f"theta_ov = {math.degrees(self.critical_unlock_angle):.3f} deg, "
                f"M_act = {self.retraction_moment / 1e3:.4f} kN*m")


def fold_from_branch(model, br: cont.Branch, sp, piece: str = "") -> Fold:
    """A ``Fold`` from an LP special point of a branch traced in the retraction moment (or in
    the unlock force): its kind and stable side from the neighbouring points of the branch."""
    roles = model.roles
    param = str(br.param)
    i = sp.index
    th = br.observables[OVERCENTRE]
    v = br.param_values(param)
    j0, j1 = max(i - 1, 0), min(i + 1, len(br) - 1)
    kind, stable_below = "", None
    if j0 < i < j1:
        lo, hi = (j0, j1) if th[j0] < th[j1] else (j1, j0)
        kind = "max" if v[i] >= max(v[lo], v[hi]) else ("min" if v[i] <= min(v[lo], v[hi]) else "")
        if br.stability is not None:
            s_lo, s_hi = bool(br.stability[lo] > 0), bool(br.stability[hi] > 0)
            stable_below = s_lo if s_lo != s_hi else None
    return Fold(float(sp.p[roles.retraction_moment.name]),
                float(sp.p[roles.unlock_force.name]) if roles.unlock_force.parameter else 0.0,
                float(sp.observables[OVERCENTRE]), float(sp.observables[RETRACTION]), piece, kind,
                stable_below, sp.x, np.array([sp.p[n] for n in model.param_names]))


def fold_search(model, p: np.ndarray, lo: float, hi: float, n: int = 48, free: str | None = None,
                theta_s: float | None = None) -> list[Fold]:
    """Folds in ``free`` (default the retraction moment) of the static states at the parameters
    p for theta_ov in (lo, hi) (rad): the local extrema of ``free`` along a grid of ``n`` static
    states, each located by Newton on the minimally augmented fold system
    (``continuation.locate_fold``).  Sorted by theta_ov."""
    from ..errors import AssemblyError
    from ..model import checks
    from .problems import equilibrium_problem

    p = checks.parameters(model, p, "fold_search: p")
    lo, hi = checks.number(lo, "fold_search: lo (rad)"), checks.number(hi, "fold_search: hi (rad)")
    n = checks.count(n, "fold_search: n", minimum=3)
    free = model.roles.retraction_moment.name if free is None else free
    ip = model.param_index(free)
    grid = np.linspace(lo, hi, n)
    states, vals, seed = [], [], None
    for th in grid:
        try:
            x, pe = model.static_state(float(th), p, free=free, seed=seed)
        except AssemblyError:
            # the loops do not close there, or ``free`` drops out of the balance (the moment at a
            # straight side-stay): a gap in the grid, no extremum is read across it
            states.append(None)
            vals.append(np.nan)
            seed = None
            continue
        seed = x[: model.nq]
        states.append((x, pe))
        vals.append(pe[ip])
    d = np.diff(vals)
    out = []
    for i in range(1, len(d)):
        if not (np.isfinite(d[i - 1]) and np.isfinite(d[i])) or np.sign(d[i - 1]) == np.sign(d[i]):
            continue
        x, pe = states[i]
        prob = equilibrium_problem(model, x, pe)
        fp = cont.locate_fold(prob, x, pe, param=free)
        if not fp.converged:
            continue
        pf = prob.p_vector(fp.p)
        theta = model.overcentre_angle(fp.x)
        kind = "max" if d[i - 1] > 0 else "min"
        k_before = model.reduced_stiffness(*states[i - 1])
        roles = model.roles
        out.append(Fold(float(roles.retraction_moment.value(pf)),
                        float(roles.unlock_force.value(pf)) if roles.unlock_force.present else 0.0,
                        theta, model.retraction_angle(fp.x),
                        piece_of(theta, theta_s) if theta_s is not None else "", kind, bool(k_before > 0), fp.x, pf))
    return sorted(out, key=lambda f: f.theta_ov)


#: the second unlock force (N) of the two static states that give b = dM/dF_u (any value: linear)
F_REF = 1000.0


@dataclass(frozen=True)
class MomentLine:
    """At one theta_ov (rad) the equilibrium retraction moment is affine in the unlock force,
    M(F_u) = a + F_u b (N*m), the balances being linear in both; da, db are the derivatives along
    theta_ov (IFT tangents).  Folds in M at fixed F_u are where a' + F_u b' = 0, so the fold
    locus is F_u = -a'/b'."""
    theta_ov: float
    a: float
    b: float
    da: float
    db: float
    dtheta1: float               # dtheta1/dtheta_ov
    x: np.ndarray                # the static state at F_u = 0

    def moment(self, unlock_force: float) -> float:
        return self.a + unlock_force * self.b

    def fold_force(self) -> float:
        """F_u of the fold locus at this theta_ov."""
        return -self.da / self.db if self.db != 0 else math.nan

    def stiffness(self, unlock_force: float) -> float:
        """K = M' theta1' at fixed F_u (N*m/rad), > 0 stable."""
        return (self.da + unlock_force * self.db) * self.dtheta1


def moment_line(model, theta_ov: float, p: np.ndarray, seed: np.ndarray | None = None) -> MomentLine:
    """a, b and their theta_ov-derivatives at theta_ov: two static states (F_u = 0 and F_REF, the
    moment free) at one geometry and their tangents."""
    from ..model import statics

    roles = model.roles
    iF, moment = roles.unlock_force.index, roles.retraction_moment.name
    p0 = np.asarray(p, float).copy()
    p0[iF] = 0.0
    x0, pa = model.static_state(theta_ov, p0, free=moment, seed=seed)
    p1 = p0.copy()
    p1[iF] = F_REF
    x1, pb = model.static_state(theta_ov, p1, free=moment, seed=x0[: model.nq])
    dx0, da = statics.tangent(model, x0, pa, moment)
    _, d1 = statics.tangent(model, x1, pb, moment)
    a = roles.retraction_moment.value(pa)
    b = (roles.retraction_moment.value(pb) - a) / F_REF
    return MomentLine(float(theta_ov), a, b, da, (d1 - da) / F_REF,
                      float(model.retraction_gradient() @ dx0[: model.nq]), x0)
