"""Observables of the down-lock by sweeping theta_ov (works on ``Gear`` and ``PaperModel``).

Why a sweep instead of continuation: theta_ov is a global coordinate of the 1-DOF mechanism,
so every equilibrium is ``static_state(theta_ov)``; and the balances are linear in M_act and F_u,
so on the whole configuration curve

    M_act(s; F_u) = a(s) + F_u b(s),          s = theta_ov,

with a = M_act at F_u = 0 and b = dM_act/dF_u, from two static_state solves at the same geometry.
With theta1' = dtheta1/ds and the reduced stiffness K = M_act'(s) theta1'(s) (virtual work, see
``PaperModel.reduced_stiffness``):

* folds in M_act at fixed F_u: K = 0, i.e. zeros of a' + F_u b'.  Because a and b both go like
  1/theta1' where the side-stay is straight, the sweep locates them as the zeros of the smooth
  ``psi(s) = (a' + F_u b') theta1'^2`` (psi stays finite where theta1' = 0);
* fold locus in (M_act, F_u): F_u(s) = -a'/b'; the cusp, where two folds merge, is an extremum of
  it: d/ds(a'/b') = 0 <=> a'' b' - a' b'' = 0 (then also a'' + F_u b'' = 0);
* locked-region edges: theta1' = 0 with theta1 at a minimum (the side-stay straight): there
  M_act = G/theta1' tends to infinity ("moment tending to infinity", paper Sec. IV.C);
* unlock curve at M_act = 0: F_unlock(s) = -a/b, computed directly (static_state with F_u free),
  finite where theta1' = 0;
* theta_ov0: the stable zero of a(s) on the below side (F_u = 0, M_act = 0, no stops).

First derivatives along the curve (a', b', theta1', F_unlock') come from the implicit-function
theorem on the model's Jacobian; second derivatives (cusp) from central differences of those.
Roots are refined with brentq on a grid bracket.  All angles rad, forces N, moments N*m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .. import paper
from ..errors import GearError, NoEquilibriumError
from ..model import checks, statics
from ..units import DEG
from .branches import closing_range
from .folds import Cusp, Fold, moment_line, piece_of



@dataclass
class CurvePoint:
    theta_ov: float
    theta1: float
    dtheta1: float              # d theta1 / d theta_ov
    a: float                    # M_act at F_u = 0 (N*m)
    b: float                    # dM_act/dF_u (m)
    da: float
    db: float
    F_unlock: float             # F_u at M_act = 0 (N)
    dF_unlock: float
    x: np.ndarray               # state at F_u = 0 (a seed for the next point)

    def psi(self, F_u):
        """(a' + F_u b') theta1'^2: smooth, zero at the folds in M_act at fixed F_u."""
        return (self.da + F_u * self.db) * self.dtheta1 ** 2

    def fold_force(self):
        """F_u of the fold locus at this theta_ov: -a'/b'."""
        return -self.da / self.db if self.db != 0 else math.nan

    def M_act(self, F_u):
        return self.a + F_u * self.b

    def stiffness(self, F_u):
        """K = M_act' theta1' at fixed F_u (N*m/rad), > 0 stable."""
        return (self.da + F_u * self.db) * self.dtheta1


def curve_point(model, s, p, seed=None) -> CurvePoint:
    """a, b, the unlock force and their derivatives at theta_ov = s (three static states at one
    geometry).  Quantities that are singular here (the moment where theta1' = 0) are NaN."""
    roles = model.roles
    F = roles.unlock_force
    p = np.asarray(p, float)
    pu = p.copy()
    pu[roles.retraction_moment.index] = 0.0
    xu, puu = model.static_state(s, pu, F.name, seed=seed)
    dxu, dFu = statics.tangent(model, xu, puu, F.name)
    dth1 = float(model.retraction_gradient() @ dxu[: model.nq])
    a = b = da = db = math.nan
    try:
        line = moment_line(model, s, p, seed=xu[: model.nq])
        a, b, da, db = line.a, line.b, line.da, line.db
    except (GearError, np.linalg.LinAlgError):
        pass
    return CurvePoint(s, model.retraction_angle(xu), dth1, a, b, da, db, F.value(puu), dFu, xu)


# ----------------------------------------------------------------------------- sweep
@dataclass
class Sweep:
    model: object
    p: np.ndarray
    points: list = field(default_factory=list)
    cache: dict = field(default_factory=dict)     # refined roots, computed once per sweep

    def arr(self, name):
        return np.array([getattr(c, name) for c in self.points])

    @property
    def s(self):
        return np.array([c.theta_ov for c in self.points])

    def nearest(self, s):
        i = int(np.argmin(np.abs(self.s - s)))
        return self.points[i]

    def at(self, s) -> CurvePoint:
        """A fresh evaluation at s, seeded from the nearest grid point."""
        return curve_point(self.model, s, self.p, seed=self.nearest(s).x)


#: the sweep's default window of theta_ov (rad): the stretch the cross-check compares (the
#: regions count folds inside it only); cut to where the loops close (``branches.closing_range``)
WINDOW = (-80 * DEG, 80 * DEG)


def sweep(model, p=None, lo=None, hi=None, step=1.0 * DEG) -> Sweep:
    """Evaluate ``curve_point`` on a midpoint grid of theta_ov from lo to hi (rad; default
    ``WINDOW`` cut to where the loops close), avoiding theta_ov = 0 (where the symmetric geometry
    has theta1' = 0 exactly), walking outwards from +30 deg with seeds."""
    p = model.defaults.copy() if p is None else checks.parameters(model, p, "sweep: p")
    c_lo, c_hi = closing_range(model)
    lo = max(WINDOW[0], c_lo) if lo is None else checks.number(lo, "sweep: lo (rad)")
    hi = min(WINDOW[1], c_hi) if hi is None else checks.number(hi, "sweep: hi (rad)")
    step = checks.positive(step, "sweep: step (rad)")
    if not hi - lo >= 2 * step:
        raise NoEquilibriumError(f"sweep: theta_ov from {math.degrees(lo):.2f} to {math.degrees(hi):.2f} deg holds no "
                        f"two steps of {math.degrees(step):g} deg")
    n = int(round((hi - lo) / step))
    grid = lo + step * (np.arange(n) + 0.5)
    start = int(np.argmin(np.abs(grid - 30 * DEG)))
    pts = [None] * n
    seed = None
    for order in (range(start, n), range(start - 1, -1, -1)):
        seed = pts[start].x if pts[start] is not None else None
        for i in order:
            try:
                pts[i] = curve_point(model, grid[i], p, seed=seed)
                seed = pts[i].x
            except (GearError, np.linalg.LinAlgError):
                pts[i] = None
    return Sweep(model, p, [c for c in pts if c is not None])


def _sign_changes(s, f):
    ok = np.isfinite(f)
    out = []
    for i in range(len(s) - 1):
        if ok[i] and ok[i + 1] and f[i] * f[i + 1] < 0:
            out.append(i)
    return out


def _root(f, s0, s1, what, xtol):
    """brentq on a grid bracket; a one-line GearError (not scipy's message) if it does not hold."""
    try:
        return brentq(f, s0, s1, xtol=xtol, rtol=1e-12)
    except GearError:
        raise
    except ValueError as exc:
        raise NoEquilibriumError(f"sweep: {what} has no sign change to refine between theta_ov = {math.degrees(s0):.4f} "
                        f"and {math.degrees(s1):.4f} deg ({exc})") from None


def _refine(sw, fun, s0, s1, xtol=1e-10, what="a root"):
    """brentq on fun(CurvePoint) between two grid neighbours."""
    return _root(lambda s: fun(sw.at(s)), s0, s1, what, xtol)


# ----------------------------------------------------------------------------- observables
def locked_edges(sw: Sweep) -> tuple[float, float]:
    """theta_ov (below, above) where the side-stay is straight: theta1' = 0 with theta1 at a
    minimum (theta1' from - to + with increasing theta_ov).  The completely locked band lies
    between them; M_act -> infinity at both."""
    if "edges" in sw.cache:
        return sw.cache["edges"]
    s, d = sw.s, sw.arr("dtheta1")
    mins = [i for i in _sign_changes(s, d) if d[i] < 0 < d[i + 1]]
    above = [i for i in mins if s[i] > 0]
    below = [i for i in mins if s[i + 1] < 0]
    if not above or not below:
        raise NoEquilibriumError(f"no straight side-stay (theta1 minimum) on both sides of theta_ov = 0 in the sweep "
                        f"(theta_ov from {math.degrees(s[0]):.1f} to {math.degrees(s[-1]):.1f} deg)")
    f = lambda c: c.dtheta1
    ia, ib = above[0], below[-1]
    sw.cache["edges"] = (_refine(sw, f, s[ib], s[ib + 1]), _refine(sw, f, s[ia], s[ia + 1]))
    return sw.cache["edges"]


def theta1_zero_crossings(sw: Sweep) -> list[float]:
    """theta_ov where theta1 = 0 (the gear exactly down)."""
    s, t = sw.s, np.array([c.theta1 for c in sw.points])
    return [_refine(sw, lambda c: c.theta1, s[i], s[i + 1]) for i in _sign_changes(s, t)]


def initial_overcentre_angle(sw: Sweep) -> float:
    """theta_ov0: F_u = 0, M_act = 0, no stops: the stable zero of a(s) on the below side
    (K = a' theta1' > 0), the one nearest the locked band."""
    if "theta_ov0" in sw.cache:
        return sw.cache["theta_ov0"]
    lo, _ = locked_edges(sw)
    s, a = sw.s, sw.arr("a")
    cands = []
    for i in _sign_changes(s, a):
        if s[i + 1] < lo:
            r = _refine(sw, lambda c: c.a, s[i], s[i + 1])
            c = sw.at(r)
            if c.stiffness(0.0) > 0:
                cands.append(r)
    if not cands:
        raise NoEquilibriumError("no stable equilibrium at F_u = 0, M_act = 0 on the below side of the sweep")
    sw.cache["theta_ov0"] = max(cands)
    return sw.cache["theta_ov0"]


def folds(sw: Sweep, F_u: float, refine: bool = True) -> list[Fold]:
    """Folds in M_act at fixed F_u along the whole sweep (zeros of psi = (a' + F_u b') theta1'^2),
    refined by brentq (``refine=False``: grid resolution, linear interpolation).  Their piece is
    given by the sweep's locked edges when both were found."""
    F_u = checks.number(F_u, "folds: F_u (N)")
    s = sw.s
    psi = np.array([c.psi(F_u) for c in sw.points])
    out = []
    for i in _sign_changes(s, psi):
        if refine:
            r = _refine(sw, lambda c: c.psi(F_u), s[i], s[i + 1])
            c = sw.at(r)
        else:
            w = psi[i] / (psi[i] - psi[i + 1])
            r = s[i] + w * (s[i + 1] - s[i])
            c = sw.points[i] if w < 0.5 else sw.points[i + 1]
        k_before = sw.points[i].stiffness(F_u)
        k_after = sw.points[i + 1].stiffness(F_u)
        if not (k_before * k_after < 0):
            continue      # psi changed sign with theta1' (not a fold)
        # a' + F_u b' falls through zero at a maximum of the moment along theta_ov
        rising = sw.points[i].da + F_u * sw.points[i].db > 0
        out.append(Fold(c.M_act(F_u), F_u, r, c.theta1, _piece(sw, r), "max" if rising else "min",
                        bool(k_before > 0), c.x))
    return out


def _piece(sw: Sweep, theta_ov: float) -> str:
    try:
        return piece_of(theta_ov, locked_edges(sw)[1])
    except GearError:
        return ""


def fold_locus(sw: Sweep):
    """(theta_ov, F_u, M_act) of the fold locus on the sweep grid."""
    s = sw.s
    F = np.array([c.fold_force() for c in sw.points])
    M = np.array([c.M_act(f) if np.isfinite(f) else math.nan for c, f in zip(sw.points, F)])
    return s, F, M


def _fold_force_at(sw, s):
    return sw.at(s).fold_force()


def cusp(sw: Sweep, side="above", h=2e-4) -> Cusp:
    """The cusp of the fold locus on one side: where the two folds of that branch merge, the
    extremum of F_fold(s) = -a'/b' next to the locked edge (a maximum on the above side, where
    F_u unlocks; a minimum on the below side).  Located by brentq on dF_fold/ds (central
    differences of the IFT values of a', b'), bracketed on the grid."""
    lo_e, hi_e = locked_edges(sw)
    s, F, _ = fold_locus(sw)
    sgn = 1.0 if side == "above" else -1.0
    sel = (s > hi_e) if side == "above" else (s < lo_e)
    idx = np.where(sel & np.isfinite(F))[0]
    if idx.size < 3:
        raise NoEquilibriumError(f"no fold locus on the {side} side of the sweep")
    # the connected stretch of the locus that starts at the locked edge
    if side == "below":
        idx = idx[::-1]
    stretch = [idx[0]]
    for i in idx[1:]:
        if abs(i - stretch[-1]) != 1 or abs(F[i] - F[stretch[-1]]) > 0.25 * (abs(F[i]) + abs(F[stretch[-1]]) + 1e3):
            break
        stretch.append(i)
    stretch = np.array(sorted(stretch))
    k = stretch[int(np.argmax(sgn * F[stretch]))]
    if k in (stretch[0], stretch[-1]):
        raise NoEquilibriumError(f"the fold locus on the {side} side has no interior extremum in the sweep")
    d = lambda x: (_fold_force_at(sw, x + h) - _fold_force_at(sw, x - h)) / (2 * h)
    s0, s1 = s[k - 1], s[k + 1]
    d0, d1 = d(s0), d(s1)
    if d0 * d1 > 0:       # the extremum is between k-1 and k or k and k+1: narrow by the middle
        dm = d(s[k])
        s0, s1 = (s[k - 1], s[k]) if d0 * dm < 0 else (s[k], s[k + 1])
    r = _root(d, s0, s1, f"dF_fold/dtheta_ov at the {side} cusp", 1e-9)
    Fc = _fold_force_at(sw, r)
    # one-sided slopes at two step sizes: at a smooth extremum they shrink with the step (~ F'' h/2),
    # at a corner (a kink of the formulation) they stay finite
    def one_sided(hh):
        return ((Fc - _fold_force_at(sw, r - hh)) / hh, (_fold_force_at(sw, r + hh) - Fc) / hh)
    left, right = one_sided(h)
    left4, right4 = one_sided(4 * h)
    shrink = (abs(left4) + abs(right4)) / max(abs(left) + abs(right), 1e-300)
    kind = "corner" if shrink < 2.0 else "smooth"
    c0 = sw.at(r)
    cm, cp = sw.at(r - h), sw.at(r + h)
    a2 = (cp.da - cm.da) / (2 * h)
    b2 = (cp.db - cm.db) / (2 * h)
    return Cusp(Fc, r, c0.M_act(Fc), side, shape=kind,
                diagnostics=dict(slopes=(left, right), a2_plus_Fb2=a2 + Fc * b2, scale=abs(a2) + abs(Fc * b2)))


def operating_state(sw: Sweep, F_u: float) -> float:
    """theta_ov of the gear at M_act = 0 after the unlock force is ramped from 0 to F_u (no stops):
    starting at theta_ov0, the state follows the unlock curve F_unlock(s) upwards; where that curve
    has a maximum below F_u the links snap to the next stable point.  So it is the first s above
    theta_ov0 where F_unlock(s) reaches F_u from below."""
    F_u = checks.number(F_u, "operating_state: F_u (N)")
    s0 = initial_overcentre_angle(sw)
    if F_u <= 0:
        return s0
    s, F = sw.s, sw.arr("F_unlock")
    for i in range(len(s) - 1):
        if s[i + 1] <= s0 or not (np.isfinite(F[i]) and np.isfinite(F[i + 1])):
            continue
        if F[i] < F_u <= F[i + 1]:
            return _refine(sw, lambda c: c.F_unlock - F_u, s[i], s[i + 1])
    raise NoEquilibriumError(f"F_u = {F_u:g} N never balances the spring at M_act = 0 in the sweep")


def region(sw: Sweep, F_u: float) -> str:
    """Which of the paper's five regions (Fig. 8) the unlock force F_u puts the gear in.

    With s* = ``operating_state`` (the gear at M_act = 0 after applying F_u) and the locked band
    (lo, hi) between the straight-side-stay angles:
      * lo < s* < hi: ``locked`` -- theta1 cannot grow: M_act -> infinity at both edges;
      * s* > hi: above over-centre.  Increasing M_act moves the stable branch to larger theta_ov
        (K = M_act' theta1' > 0 with theta1' > 0).  If a fold of that branch (K from + to -) lies
        ahead, M_act has a maximum there (FP_u^1, M_act > 0 since M_act rose from 0): the gear
        jumps at it, ``above_incomplete``; no fold ahead: ``above_unlocked``;
      * s* < lo: below over-centre, the same with theta_ov decreasing (theta1' < 0):
        ``below_incomplete`` or ``below_unlocked``.
    Only folds within the sweep count (|theta_ov| up to 80 deg by default)."""
    F_u = checks.number(F_u, "region: F_u (N)")
    lo, hi = locked_edges(sw)
    s_star = operating_state(sw, F_u)
    if lo < s_star < hi:
        return "locked"
    fl = folds(sw, F_u, refine=False)
    if s_star >= hi:
        ahead = [f for f in fl if f.theta_ov > s_star and f.stable_below]
        return "above_incomplete" if ahead else "above_unlocked"
    ahead = [f for f in fl if f.theta_ov < s_star and not f.stable_below]
    return "below_incomplete" if ahead else "below_unlocked"


def edge_forces(sw: Sweep) -> tuple[float, float]:
    """F_u of the unlock curve at the two locked edges: the locked region's F_u band."""
    lo, hi = locked_edges(sw)
    return sw.at(lo).F_unlock, sw.at(hi).F_unlock


def observables(model, p=None, forces=paper.CASE_FORCES, sw=None) -> dict:
    """The table of MODEL-NOTES for one model: angles in rad, forces in N."""
    sw = sweep(model, p) if sw is None else sw
    out = dict()
    lo, hi = locked_edges(sw)
    out["structural_angle"] = hi
    out["structural_angle_below"] = lo
    z = [t for t in theta1_zero_crossings(sw) if t > hi]
    out["theta1_zero_above"] = z[0] if z else math.nan
    try:
        out["theta_ov0"] = initial_overcentre_angle(sw)
    except GearError:
        out["theta_ov0"] = math.nan
    try:
        c = cusp(sw, "above")
        out.update(critical_unlock_force=c.critical_unlock_force, critical_unlock_angle=c.critical_unlock_angle,
                   cusp_M_act=c.retraction_moment, cusp_kind=c.shape)
        try:
            # where the gear sits (M_act = 0) when driven by exactly the critical force: the other
            # reading of the paper's "critical unlocked position" (Sec. V.C's 20-33.6 deg band)
            out["operating_angle_at_critical_force"] = operating_state(sw, c.critical_unlock_force)
        except GearError:
            out["operating_angle_at_critical_force"] = math.nan
    except GearError:
        out.update(critical_unlock_force=math.nan, critical_unlock_angle=math.nan,
                   cusp_M_act=math.nan, cusp_kind="none", operating_angle_at_critical_force=math.nan)
    Fe_lo, Fe_hi = edge_forces(sw)
    out["edge_force_below"], out["edge_force_above"] = Fe_lo, Fe_hi
    regs = {}
    for F in forces:
        try:
            regs[F] = region(sw, F)
        except GearError:
            regs[F] = "undetermined"
    out["regions"] = regs
    return out
