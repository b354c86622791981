"""The quasi-static algorithms, written once for any model (``mlg_pin.model.protocol.Model``).

Pinocchio-style free functions ``algorithm(model, ...)``: a model supplies its equations, their
Jacobian, the assembly of its loops and two observables (theta_ov, theta1); everything here is
built from those.  SI throughout (rad, N, N*m).

The mechanism has one degree of freedom and theta_ov is a global coordinate of it, so most
questions reduce to one linear solve at an assembled configuration q(theta_ov): at fixed q the
force rows are affine in the internal forces f = x[nq:] and in each affine parameter,

    F_force(q, f; p) = F0 + A f + c_j p_j                       (A = dF_force/df)

which makes the static state at a prescribed theta_ov (``static_state``: f and one free parameter)
and the stop state (``stop_state``: f and the stop's reaction r) square linear systems.  The same
system with the stop column gives ``holding_moment``: the moment between the lock links that holds
theta_ov, i.e. the negative of the loads' generalized force along the mechanism (virtual work).
It is regular where the retraction moment that would hold the state diverges (straight
side-stay), so the one search for equilibria (``equilibria``) brackets its zeros.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import AssemblyError, ConvergenceError, GearError, InputError, NoEquilibriumError, ParameterError
from . import checks

#: a force balance whose (column-scaled) condition number exceeds this is singular: the free
#: unknown drops out of the balance (e.g. the retraction moment where dtheta1/dtheta_ov = 0)
SINGULAR_CONDITION = 1e12


# ----------------------------------------------------------------------------- force balance
def _force_balance(model, q: np.ndarray, p: np.ndarray, free: int | None, what: str) -> np.ndarray:
    """Solve the force rows at configuration q for the internal forces and one more unknown: the
    parameter ``free`` (its column of dF/dp; p[free] must be 0 so that the column carries its
    whole affine effect), or with ``free=None`` the stop reaction (``model.stop_column``).
    One evaluation of the model.  Returns (f, value)."""
    nq = model.nq
    x = np.concatenate([q, np.zeros(model.nx - nq)])
    F, Jx, Jp = model.residual_and_jacobian(x, p)
    col = model.stop_column(x) if free is None else Jp[:, free]
    rows = model.force_rows
    A = np.hstack([Jx[rows, nq:], col[rows, None]])
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    cond = np.linalg.cond(A / scale)
    if not np.isfinite(cond) or cond > SINGULAR_CONDITION:
        raise AssemblyError(f"the force balance is singular at this configuration ({what} drops out)")
    with np.errstate(over="ignore", invalid="ignore"):
        sol = np.linalg.solve(A, -F[rows])
        # loads near the float range (|p| ~ 1e300) overflow in the products of the balance
        ok = np.all(np.isfinite(F)) and np.all(np.isfinite(sol)) and np.all(np.isfinite(A @ sol))
    if not ok:
        i = int(np.argmax(np.abs(p)))
        raise ConvergenceError(f"the force balance for {what} overflows in double precision (the largest "
                               f"parameter is {model.param_names[i]} = {p[i]:.3g} in SI): reduce it")
    return sol


def static_state(model, theta_ov: float, p: np.ndarray, free: str | None = None,
                 seed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The equilibrium at a prescribed theta_ov (rad): assemble the loops, then solve the (linear)
    force balance for the internal forces and the one ``free`` parameter (default: the retraction
    moment; any of ``model.affine_parameters``).  Returns (x, p) with p[free] solved."""
    theta_ov = checks.number(theta_ov, "static_state: theta_ov (rad)")
    p = checks.parameters(model, p, "static_state: p")
    model = model.at(p)               # the gear at p's geometry (geometric parameters)
    seed = checks.seed(model, seed, "static_state: seed")
    free = model.roles.retraction_moment.name if free is None else free
    idx = model.param_index(free)
    if free not in model.affine_parameters:
        raise ParameterError(f"'{free}' does not enter the balances linearly; free one of "
                             f"{', '.join(model.affine_parameters)} (or use solve_equilibrium)")
    q = model.assemble(theta_ov, seed=seed)
    p0 = p.copy()
    p0[idx] = 0.0
    sol = _force_balance(model, q, p0, idx, f"'{free}'")
    p[idx] = sol[-1]
    x = np.concatenate([q, sol[:-1]])
    r = model.residual(x, p)
    if np.linalg.norm(r) > 1e-6 * (1.0 + np.abs(x[model.nq:]).max()):
        raise ConvergenceError(f"'{free}' does not enter the equilibrium linearly; use solve_equilibrium")
    return x, p


@dataclass(frozen=True)
class StopState:
    """Resting on the over-centre stop: the state, the stop's reaction moment (N*m, positive
    pushing theta_ov up; >= 0 means the links press on the stop) and the residual of
    F(x; p) + r * stop_column = 0."""
    x: np.ndarray
    stop_reaction: float
    in_contact: bool
    residual_norm: float


def stop_angle(model, p: np.ndarray) -> float:
    """The lowest theta_ov (rad) the stop allows, at the parameters p."""
    return model.roles.stop_angle.value(checks.parameters(model, p, "stop_angle: p"))


def stop_state(model, p: np.ndarray, angle: float | None = None, seed: np.ndarray | None = None) -> StopState:
    """The equilibrium resting on the stop (theta_ov = ``angle``, default the stop's), with the
    stop's reaction moment solved together with the internal forces."""
    p = checks.parameters(model, p, "stop_state: p")
    model = model.at(p)
    seed = checks.seed(model, seed, "stop_state: seed")
    angle = stop_angle(model, p) if angle is None else checks.number(angle, "stop_state: angle (rad)")
    q = model.assemble(angle, seed=seed)
    sol = _force_balance(model, q, p, None, "the stop reaction")
    x = np.concatenate([q, sol[:-1]])
    r = float(sol[-1])
    with np.errstate(over="ignore", invalid="ignore"):
        F = model.residual(x, p) + r * model.stop_column(x)
        norm = float(np.linalg.norm(F))
    if not math.isfinite(norm):
        i = int(np.argmax(np.abs(p)))
        raise ConvergenceError(f"the stop state's balance overflows in double precision (the largest "
                               f"parameter is {model.param_names[i]} = {p[i]:.3g} in SI): reduce it")
    return StopState(x, r, bool(r >= 0.0), norm)


def holding_moment(model, theta_ov: float, p: np.ndarray, seed: np.ndarray | None = None
                   ) -> tuple[float, np.ndarray]:
    """The moment r (N*m) that a stop at theta_ov would have to exert to hold the mechanism there
    at the parameters p, and the state x.  r = 0 at an equilibrium; by virtual work r is minus the
    loads' generalized force along theta_ov, so the equilibrium is stable where r rises through
    zero with theta_ov (dr/dtheta_ov is the reduced stiffness there)."""
    theta_ov = checks.number(theta_ov, "holding_moment: theta_ov (rad)")
    p = checks.parameters(model, p, "holding_moment: p")
    model = model.at(p)
    q = model.assemble(theta_ov, seed=checks.seed(model, seed, "holding_moment: seed"))
    sol = _force_balance(model, q, p, None, "the holding moment")
    return float(sol[-1]), np.concatenate([q, sol[:-1]])


# ----------------------------------------------------------------------------- Newton
def solve_equilibrium(model, x0: np.ndarray, p: np.ndarray, tol: float = 1e-9, max_iter: int = 50) -> np.ndarray:
    """Newton on F(x; p) = 0 from x0, damped to configuration steps of at most 0.2 (rad or m);
    converged when the geometric rows are below ``tol`` (m, rad) and the force rows below ``tol``
    relative to the largest internal force.  Raises ConvergenceError on failure."""
    x = checks.state(model, x0, "solve_equilibrium: x0")
    p = checks.parameters(model, p, "solve_equilibrium: p")
    model = model.at(p)
    tol = checks.positive(tol, "solve_equilibrium: tol")
    max_iter = checks.count(max_iter, "solve_equilibrium: max_iter")
    nq, rows, geo = model.nq, model.force_rows, model.geometry_rows
    fq = fc = math.inf
    for _ in range(max_iter):
        F, Jx, _ = model.residual_and_jacobian(x, p)
        fq = np.linalg.norm(F[rows]) / max(1.0, np.abs(x[nq:]).max())
        fc = np.linalg.norm(F[geo])
        if fq < tol and fc < tol:
            model.check_solution(x, "the equilibrium found by solve_equilibrium")
            return x
        try:
            dx = np.linalg.solve(Jx, -F)
        except np.linalg.LinAlgError:
            raise ConvergenceError("equilibrium Newton: singular Jacobian (a fold or a "
                                   "singular configuration)") from None
        s = float(np.max(np.abs(dx[:nq])))
        if s > 0.2:
            dx *= 0.2 / s
        x += dx
    raise ConvergenceError(f"equilibrium Newton did not converge in {max_iter} steps "
                           f"(force residual {fq:.3g}, closure {fc:.3g})")


# ----------------------------------------------------------------------------- seeds
def parameter_tangent(model, x: np.ndarray, p: np.ndarray, names, jac=None) -> np.ndarray:
    """dx/dp (nx x len(names)) of the equilibrium x at p in the parameters ``names``, the others
    fixed: the implicit-function theorem on F(x; p) = 0, dx/dp = -F_x^{-1} F_p.  The first-order
    prediction of the equilibrium of a nearby design is x + dx/dp dp.  F_x is singular at a fold
    (and a cusp): there use ``seed_state``.  A geometric parameter's column needs
    ``model.differentiating``.  ``jac``: (Jx, Jp) at (x, p) if already evaluated."""
    x = checks.state(model, x, "parameter_tangent: x")
    p = checks.parameters(model, p, "parameter_tangent: p")
    idx = [model.param_index(n) for n in names]
    Jx, Jp = model.jacobian(x, p) if jac is None else jac
    cols = Jp[:, idx]
    if not np.all(np.isfinite(cols)):
        bad = [n for n, c in zip(names, cols.T) if not np.all(np.isfinite(c))]
        raise InputError(f"parameter_tangent: no derivative in {', '.join(bad)} (a geometric parameter: "
                         f"use model.differentiating({bad!r}))")
    return -np.linalg.solve(Jx, cols)


def seed_state(model, x: np.ndarray, p: np.ndarray, free: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A state ``x`` of another design (other parameters, another geometry) moved onto the static
    states of the design ``p`` at x's theta_ov: the loops closed at p's geometry by Newton from x's
    configuration, the internal forces and ``free`` (default the retraction moment) from p's
    force balance.  At a fixed theta_ov this is regular where the first-order prediction at fixed
    loads (``parameter_tangent``) is singular, at a fold or a cusp, and it is exact rather than
    first order, for one assembly and one linear solve.  A seed for a solve at p; raises
    GearError where x's theta_ov does not assemble at p or the balance is singular there."""
    x = checks.state(model, x, "seed_state: x")
    return static_state(model, model.overcentre_angle(x), p, free=free, seed=x[: model.nq])


# ----------------------------------------------------------------------------- tangents
def _overcentre_row(model) -> np.ndarray:
    row = np.zeros(model.nx)
    row[: model.nq] = model.overcentre_gradient()
    return row


def tangent(model, x: np.ndarray, p: np.ndarray, free: str | None = None, jac=None) -> tuple[np.ndarray, float]:
    """(dx/dtheta_ov, dp_free/dtheta_ov) along the static states with ``free`` (default the
    retraction moment) solved: the implicit-function theorem on F = 0, theta_ov(x) = s, solved in
    scaled unknowns (state scale, unit free column) because near a straight side-stay
    dp_free/dtheta_ov grows without bound.  ``jac``: (Jx, Jp) at (x, p) if already evaluated."""
    x = checks.state(model, x, "tangent: x")
    p = checks.parameters(model, p, "tangent: p")
    free = model.roles.retraction_moment.name if free is None else free
    Jx, Jp = model.jacobian(x, p) if jac is None else jac
    n = model.nx
    S = model.state_scale()
    col = Jp[:, model.param_index(free)]
    cs = max(float(np.abs(col).max()), 1e-300)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = Jx * S[None, :]
    M[:n, n] = col / cs
    M[n, :n] = _overcentre_row(model) * S
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    y = np.linalg.solve(M, rhs)
    return y[:n] * S, float(y[n] / cs)


def configuration_tangent(model, q: np.ndarray, jac=None) -> np.ndarray:
    """dq/dtheta_ov along the closed-loop configurations (nq): the geometric rows' Jacobian has
    the tangent as its null vector, normalised by d theta_ov = 1."""
    q = checks.configuration(model, q, "configuration_tangent: q")
    if jac is None:
        jac = model.jacobian(np.concatenate([q[: model.nq], np.zeros(model.nx - model.nq)]),
                             model.defaults)
    Jx = jac[0]
    A = np.vstack([Jx[model.geometry_rows, : model.nq], model.overcentre_gradient()])
    rhs = np.zeros(A.shape[0])
    rhs[-1] = 1.0
    return np.linalg.solve(A, rhs)


def reduced_stiffness(model, x: np.ndarray, p: np.ndarray, jac=None) -> float:
    """Stiffness of the equilibrium about theta_ov (N*m/rad) at fixed parameters: > 0 stable,
    < 0 unstable, 0 at a fold.

    Virtual work: on the one-degree-of-freedom curve (coordinate s = theta_ov) the retraction
    moment M does the work M dtheta1 = M theta1'(s) ds and the other loads give -U'(s); the
    equilibrium moment is M_eq(s) = U'/theta1'.  The stiffness at fixed M is K = U'' - M theta1'',
    and differentiating M_eq theta1' = U' gives, at M = M_eq, K = M_eq'(s) theta1'(s): one
    tangent of the static states with the retraction moment free.  (For the exact model this is
    the Hessian of the Lagrangian projected on the constraint manifold, z^T K z, to rounding.)"""
    dx, dM = tangent(model, x, p, jac=jac)
    return float(dM * (model.retraction_gradient() @ dx[: model.nq]))


def retraction_slope(model, q: np.ndarray, jac=None) -> float:
    """dtheta1/dtheta_ov at the configuration q: 0 where the side-stay is straight."""
    return float(model.retraction_gradient() @ configuration_tangent(model, q, jac))


# ----------------------------------------------------------------------------- walk and bracket
def bracketed_root(f, a: float, b: float, what: str, xtol: float = 1e-12) -> float:
    """brentq on f in [a, b] (rad), for a bracket a walk found: if f no longer changes sign there
    on re-evaluation (noise at a grid point), a one-line NoEquilibriumError naming ``what`` and the
    bracket instead of scipy's message; f's own GearErrors pass through."""
    try:
        return brentq(f, a, b, xtol=xtol)
    except GearError:
        raise
    except ValueError as exc:
        raise NoEquilibriumError(f"{what}: no sign change to refine between theta_ov = {math.degrees(a):.4f} and "
                                 f"{math.degrees(b):.4f} deg ({exc})") from None


@dataclass(frozen=True)
class Walk:
    """What ``walk`` found: ``roots`` [(theta_ov, seed)] in walking order (rad; the seed the
    refinement used, to evaluate the state there again), the angles walked (``walked``: each
    evaluated, in order) with their ``values``, and whether the walk ended early at an angle
    that does not assemble (``broken``)."""
    roots: list
    walked: list
    values: list
    broken: bool

    @property
    def end(self) -> float | None:
        """The last angle evaluated (rad), None if none was."""
        return self.walked[-1] if self.walked else None


def walk(f, grid, what: str, seed=None, rising: bool = False, every: bool = False, skip: bool = False,
         rolling: bool = False, xtol: float = 1e-12) -> Walk:
    """The one walk along the over-centre angle: evaluate ``f(theta_ov, seed) -> (value, seed)`` at
    each angle of ``grid`` (rad) in order, each seeded by the last (the configuration curve is
    followed, a few Newton steps from point to point), bracket where the value changes sign
    between neighbours (``rising``: only from - to +), and refine the bracket by brentq
    (``bracketed_root``, naming ``what``) with f seeded by the bracket's first point (``rolling``:
    by the last evaluation, as the walk goes).  A value exactly 0 at a grid point is a root there.
    The first root ends the walk unless ``every``.  At an angle that does not assemble
    (AssemblyError) the walk ends (``broken``), or with ``skip`` goes on unseeded past it; NaN
    values bracket nothing."""
    roots, walked, values = [], [], []
    prev = None                        # (theta_ov, value, seed) of the last point evaluated
    last = [seed]
    for t in grid:
        t = float(t)
        try:
            v, s = f(t, last[0])
        except AssemblyError:
            if not skip:
                return Walk(roots, walked, values, True)
            prev, last[0] = None, None
            continue
        walked.append(t)
        values.append(v)
        last[0] = s
        if prev is not None and np.isfinite(prev[1]) and np.isfinite(v):
            a, va, sa = prev
            root = None
            if v == 0.0 and (va < 0.0 or not rising):
                root = (t, sa)
            elif (va < 0.0 < v) if rising else (np.sign(va) != np.sign(v) and va != 0.0):
                if rolling:
                    def g(u):
                        w, last[0] = f(u, last[0])
                        return w
                else:
                    def g(u):
                        return f(u, sa)[0]
                root = (bracketed_root(g, a, t, what, xtol), sa)
            if root is not None:
                roots.append(root)
                if not every:
                    break
        prev = (t, v, s)
    return Walk(roots, walked, values, False)


# ----------------------------------------------------------------------------- equilibria
@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium at given parameters: theta_ov (rad), the state, and its reduced stiffness
    (N*m/rad; > 0 stable)."""
    theta_ov: float
    x: np.ndarray
    stiffness: float

    @property
    def stable(self) -> bool:
        return self.stiffness > 0


def equilibria(model, p: np.ndarray, lo: float, hi: float, n: int = 60, xtol: float = 1e-13,
               theta1_max: float | None = None) -> list[Equilibrium]:
    """Every equilibrium with theta_ov in [lo, hi] (rad) at the parameters p: the zeros of the
    holding moment on a grid of ``n`` angles, refined by brentq, in increasing theta_ov.  States
    with theta1 above ``theta1_max`` (rad) are left out (past the up-lock)."""
    p = checks.parameters(model, p, "equilibria: p")
    model = model.at(p)
    lo, hi = checks.number(lo, "equilibria: lo (rad)"), checks.number(hi, "equilibria: hi (rad)")
    if not lo < hi:
        raise InputError(f"equilibria: the interval [lo, hi] = [{lo:g}, {hi:g}] rad is empty (needs lo < hi)")
    n = checks.count(n, "equilibria: n (grid points)", minimum=2)
    xtol = checks.positive(xtol, "equilibria: xtol")
    theta1_max = checks.optional_number(theta1_max, "equilibria: theta1_max (rad)")

    def holding(t, seed):
        r, x = holding_moment(model, t, p, seed=seed)
        if theta1_max is not None and model.retraction_angle(x) > theta1_max:
            r = math.nan               # past the up-lock: no equilibrium of the gear
        return r, x[: model.nq]

    found = walk(holding, np.linspace(lo, hi, n), "an equilibrium (holding moment 0)", every=True, skip=True,
                 xtol=xtol)
    out = []
    for t, s0 in found.roots:
        _, x = holding_moment(model, t, p, seed=s0)
        out.append(Equilibrium(float(t), x, _equilibrium_stiffness(model, x, p)))
    return out


def _equilibrium_stiffness(model, x: np.ndarray, p: np.ndarray) -> float:
    """The reduced stiffness of an equilibrium found by ``equilibria``: ``reduced_stiffness``
    where the retraction moment acts along the mechanism, else (at a straight side-stay, where
    it drops out) the slope of the holding moment by central differences."""
    try:
        return reduced_stiffness(model, x, p)
    except np.linalg.LinAlgError:
        t = model.overcentre_angle(x)
        h = 1e-6
        return (holding_moment(model, t + h, p, seed=x[: model.nq])[0]
                - holding_moment(model, t - h, p, seed=x[: model.nq])[0]) / (2 * h)


def stable_equilibrium(model, p: np.ndarray, lo: float, hi: float, n: int = 60, pick: str = "first",
                       theta1_max: float | None = None) -> Equilibrium:
    """The stable equilibrium with theta_ov in [lo, hi]: the first (lowest theta_ov) or, with
    ``pick="last"``, the highest of ``equilibria``.  Raises NoEquilibriumError if there is none."""
    if pick not in ("first", "last"):
        raise InputError(f"stable_equilibrium: pick = {str(pick)[:40]!r} must be 'first' or 'last'")
    stable = [e for e in equilibria(model, p, lo, hi, n, theta1_max=theta1_max) if e.stable]
    if not stable:
        raise NoEquilibriumError(f"no stable equilibrium with theta_ov in [{math.degrees(lo):.1f}, "
                                 f"{math.degrees(hi):.1f}] deg at these parameters")
    return stable[0] if pick == "first" else stable[-1]
