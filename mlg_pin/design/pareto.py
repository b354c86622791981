"""The Pareto front of a multi-objective design problem, by warm-started epsilon-constraint solves
with exact gradients.

A ``Problem`` is design variables with bounds, m objectives to minimize and inequality constraints
g(x) <= 0, all given by one callable that returns their values with their exact gradients
(``Values``), and a counter of the model evaluations spent.  It knows nothing about gears: the
spring's problem is built in ``design.spring_objectives``, the analytic ones in the tests.

Why epsilon-constraint solves and not continuation of the KKT system: the front of the spring
problem starts and ends on bounds and on the lock-ability band, so its active set changes along
the way (a variable leaves its bound, the band's other edge takes over); a KKT continuation must
detect and switch at each of those events, while an SLSQP solve handles any active set, and a
warm start from the neighbouring optimum costs a few iterations.  Each solve is then checked,
not trusted (``kkt_check``).

The method (``pareto_front``):

1. the extreme points: for each objective, min f_i subject to the constraints, then (lexicographic,
   so the point is not weakly dominated) min the sum of the other objectives, normalized, with
   f_i held at its minimum.  Their payoff table gives the ideal and the nadir point, which
   normalize the objectives (0 at the ideal, 1 at the nadir);
2. a grid of bounds eps on objectives 1..m-1 (a line for two objectives, a square for three),
   between the ideal and the nadir; at each node min f_0 subject to f_j <= eps_j and the
   constraints, SLSQP on the variables scaled to [0, 1], warm-started from the optimum of the
   nearest node already solved;
3. each optimum is moved onto its active constraints (``_onto_active``), then kept only if it
   is feasible (the constraints and the bounds eps, to a tolerance) and the KKT conditions hold
   (``kkt_check``: non-negative multipliers by NNLS on the active set, residual of stationarity
   below a tolerance): that check, not SLSQP's own message, says it converged; a grid node whose
   bounds no design meets, or whose solve fails the check, is dropped (with its reason);
4. a node whose optimum another point dominates (a local optimum: the problem need not be
   convex) is solved again from the dominating point, which meets its bounds; then the
   non-dominated points among those kept, the extreme points included.

The multipliers of the bounds eps are the front's slopes: d f_0* / d eps_j = -multiplier_j
(the envelope theorem), in f_0's unit per f_j's unit: what one more unit of f_j buys in f_0.

The knee (``knee_index``): the front point farthest from the hyperplane through the extreme
points, on the ideal's side, in normalized objectives (Das 1999; Deb and Gupta 2011's distance
knee), i.e. the design where giving up a little of any objective gains the most of the others.
The single-objective optimum is the first extreme point: min f_0 subject to the constraints.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import minimize, nnls

from ..errors import InputError, MlgError


class FrontError(MlgError):
    """No front: an objective has no minimum under the constraints (the reason in words)."""


#: SLSQP's tolerance on the objective, which is scaled by the front's range (ideal to nadir): the
#: optimum to 1e-8 of that range, far below what a designer reads, and the KKT check still
#: applies; the spring front costs 184 model evaluations with it, 430 with 1e-10 and the same
#: hypervolume to 5 digits.  The closed-form tests ask 1e-15 (their front to 1e-8 relative)
FTOL = 1e-8


def to_unit_box(bounds: np.ndarray, x) -> np.ndarray:
    """A design (SI) in the box ``bounds`` (n x 2) scaled to [0, 1] per variable."""
    lo, hi = bounds.T
    return (np.asarray(x, float) - lo) / (hi - lo)


def from_unit_box(bounds: np.ndarray, z) -> np.ndarray:
    """The design (SI) at the scaled point z of the box ``bounds`` (``to_unit_box``'s inverse)."""
    lo, hi = bounds.T
    return lo + np.asarray(z, float) * (hi - lo)


@dataclass
class Values:
    """A design's objectives f (m,) and constraints g (q,) (feasible: g <= 0), each with its exact
    gradient (df (m, n), dg (q, n)) in the problem's units per SI unit of each variable."""
    f: np.ndarray
    df: np.ndarray
    g: np.ndarray
    dg: np.ndarray


@dataclass
class Problem:
    """A multi-objective problem: minimize every objective subject to g(x) <= 0 and the bounds.

    ``evaluate(x)`` returns the ``Values`` of the design x (SI) or raises an ``MlgError`` where
    they do not exist (outside the region: no lock, no cusp); ``evaluations()`` is the number of
    model evaluations spent so far (the cost both methods are compared on); ``screen(x)``, if
    given, the constraints alone at less cost (a population method skips the objectives of a
    design that breaks them); ``start`` the design the first solve starts from (default the box's
    centre); ``units`` the objectives' SI units (words, for the outputs)."""
    variables: tuple
    bounds: np.ndarray
    objectives: tuple
    constraints: tuple
    evaluate: Callable
    evaluations: Callable = field(default=lambda: 0)
    screen: Callable | None = None
    start: np.ndarray | None = None
    units: tuple = ()

    def __post_init__(self):
        self.bounds = np.asarray(self.bounds, float).reshape(-1, 2)
        if len(self.variables) != len(self.bounds):
            raise InputError(f"Pareto problem: {len(self.variables)} variables but {len(self.bounds)} bounds")
        if not np.all(np.isfinite(self.bounds)) or not np.all(self.bounds[:, 0] < self.bounds[:, 1]):
            raise InputError("Pareto problem: every bound must be finite with its low end below its high end")
        if len(self.objectives) < 2:
            raise InputError(f"Pareto problem: needs at least two objectives, got {len(self.objectives)}")
        if len(set(self.objectives)) != len(self.objectives):
            raise InputError(f"Pareto problem: an objective is named twice ({', '.join(self.objectives)})")
        self.start = self.bounds.mean(axis=1) if self.start is None else np.asarray(self.start, float)

    @property
    def n(self) -> int:
        return len(self.variables)

    @property
    def m(self) -> int:
        return len(self.objectives)

    def scale(self, x) -> np.ndarray:
        return to_unit_box(self.bounds, x)

    def unscale(self, z) -> np.ndarray:
        return from_unit_box(self.bounds, z)


@dataclass
class FrontPoint:
    """One optimum of the front: its design (SI), objectives, constraints, the bounds eps it was
    solved for (NaN for an extreme point) and the multipliers of those bounds (the front's slopes,
    d f_0* / d eps_j = -multiplier_j), the KKT residual and the solve's model evaluations."""
    design: np.ndarray
    f: np.ndarray
    g: np.ndarray
    eps: np.ndarray
    multipliers: np.ndarray
    kkt_residual: float
    iterations: int
    evaluations: int
    kind: str = "epsilon"            # "epsilon" or "extreme"


@dataclass
class Front:
    """The front (non-dominated, feasible, KKT-checked points, sorted by f_0), the extreme points
    (``extremes[i]`` minimizes objective i), the ideal and nadir points that normalize the
    objectives, the knee (index into ``points``), the rejected grid nodes with their reasons, the
    model evaluations and the wall time."""
    problem: Problem
    points: list
    extremes: list
    ideal: np.ndarray
    nadir: np.ndarray
    knee: int
    rejected: list
    evaluations: int
    wall_time: float

    @property
    def objectives(self) -> np.ndarray:
        return np.array([p.f for p in self.points])

    def normalized(self, F) -> np.ndarray:
        """Objectives scaled to 0 at the ideal point and 1 at the nadir point (``normalize``)."""
        return normalize(F, self.ideal, self.nadir)

    def hypervolume(self) -> float:
        """The front's hypervolume (``hypervolume``: normalized by its own ideal and nadir)."""
        return hypervolume(self.objectives, self.ideal, self.nadir)

    @property
    def single_objective(self) -> FrontPoint:
        """min f_0 subject to the constraints (the first extreme point)."""
        return self.extremes[0]


# ---------------------------------------------------------------------------- one solve
class _Cached:
    """The problem's values at the last design asked (SLSQP asks f, its gradient and the
    constraints at the same point separately: one evaluation each time)."""

    def __init__(self, problem: Problem):
        self.problem, self.z, self.v = problem, None, None

    def __call__(self, z) -> Values:
        z = np.asarray(z, float)
        if self.z is None or not np.array_equal(z, self.z):
            self.v = self.problem.evaluate(self.problem.unscale(np.clip(z, 0.0, 1.0)))
            self.z = z.copy()
        return self.v


def kkt_check(problem: Problem, v: Values, z, primary: int, bounded, eps, fscale, gscale,
              active_tol: float = 1e-6) -> tuple[np.ndarray, float]:
    """First-order optimality of min f_primary s.t. f_j <= eps_j (j in ``bounded``), g <= 0 and
    0 <= z <= 1, in scaled variables z and objectives f / fscale: the multipliers (>= 0, by NNLS)
    of the active constraints and bounds that best satisfy grad f + sum lambda grad c = 0, and the
    residual of that stationarity, relative to |grad f| (or to 1 if smaller).  Returns the
    multipliers of the bounds eps in physical units (d f_primary* / d eps_j = -multiplier_j; 0
    where inactive) and the residual."""
    span = problem.bounds[:, 1] - problem.bounds[:, 0]
    grad = v.df[primary] * span / fscale[primary]
    cols, owners = [], []
    for k, j in enumerate(bounded):
        if v.f[j] - eps[k] >= -active_tol * fscale[j]:
            cols.append(v.df[j] * span / fscale[j])
            owners.append(k)
    for k in range(len(v.g)):
        if v.g[k] >= -active_tol * gscale[k]:
            cols.append(v.dg[k] * span / gscale[k])
            owners.append(None)
    for i in range(problem.n):
        if z[i] <= active_tol:
            cols.append(-np.eye(problem.n)[i])
            owners.append(None)
        elif z[i] >= 1.0 - active_tol:
            cols.append(np.eye(problem.n)[i])
            owners.append(None)
    mult = np.zeros(len(bounded))
    # relative to the gradient, or to 1 where it is smaller (an interior minimum): in scaled
    # objectives and variables a unit gradient changes f by its scale across the box
    norm = max(float(np.linalg.norm(grad)), 1.0)
    if not cols:
        return mult, float(np.linalg.norm(grad)) / norm
    lam, res = nnls(np.array(cols).T, -grad)
    for c, k in enumerate(owners):
        if k is not None:
            mult[k] = lam[c] * fscale[primary] / fscale[bounded[k]]
    return mult, float(res) / norm


def _onto_active(problem: Problem, cache, z, bounded, eps, fscale, gscale, active_tol: float = 1e-6,
                 steps: int = 3) -> np.ndarray:
    """z moved onto its active constraints (values within active_tol of their bound, or beyond):
    Gauss-Newton steps dz = -J^+ c on those constraints, the variables at a bound held.  SLSQP
    may end with an active constraint broken by ~1e-9 of its scale, which buys f_0 a slope times
    that much: the front then sits off its true place by that, and its slopes by finite differences
    (and any caller's feasibility check) see it."""
    span = problem.bounds[:, 1] - problem.bounds[:, 0]
    for _ in range(steps):
        v = cache(z)
        rows, c = [], []
        for j, e in zip(bounded, eps):
            if v.f[j] - e >= -active_tol * fscale[j]:
                rows.append(v.df[j] * span / fscale[j])
                c.append((v.f[j] - e) / fscale[j])
        for k in range(len(v.g)):
            if v.g[k] >= -active_tol * gscale[k]:
                rows.append(v.dg[k] * span / gscale[k])
                c.append(v.g[k] / gscale[k])
        if not c or max(abs(x) for x in c) <= 1e-14:
            return z
        free = (z > active_tol) & (z < 1.0 - active_tol)
        J = np.array(rows)[:, free]
        dz = np.zeros_like(z)
        dz[free] = -np.linalg.lstsq(J, np.array(c), rcond=None)[0]
        z = np.clip(z + dz, 0.0, 1.0)
    return z


def _solve(problem: Problem, primary: int, bounded, eps, z0, fscale, gscale, weights=None,
           feas_tol: float = 1e-6, kkt_tol: float = 1e-4, maxiter: int = 100, ftol: float = FTOL):
    """min f_primary (or, with ``weights``, sum w_j f_j / fscale_j) s.t. f_j <= eps_j, g <= 0, from
    z0.  A FrontPoint, or the reason there is none (a string)."""
    e0, it = problem.evaluations(), 0
    cache = _Cached(problem)
    span = problem.bounds[:, 1] - problem.bounds[:, 0]
    w = np.zeros(problem.m)
    if weights is None:
        w[primary] = 1.0 / fscale[primary]
    else:
        w = np.asarray(weights, float) / fscale
    cons = [dict(type="ineq", fun=lambda z, j=j, e=e: (e - cache(z).f[j]) / fscale[j],
                 jac=lambda z, j=j: -cache(z).df[j] * span / fscale[j]) for j, e in zip(bounded, eps)]
    if len(gscale):
        cons.append(dict(type="ineq", fun=lambda z: -cache(z).g / gscale,
                         jac=lambda z: -cache(z).dg * span / gscale[:, None]))
    try:
        res = minimize(lambda z: float(w @ cache(z).f), np.clip(z0, 0.0, 1.0), jac=lambda z: (w @ cache(z).df) * span,
                       method="SLSQP", bounds=[(0.0, 1.0)] * problem.n, constraints=cons,
                       options=dict(maxiter=maxiter, ftol=ftol))
        it = int(res.nit)
        z = np.clip(res.x, 0.0, 1.0)
        z = _onto_active(problem, cache, z, bounded, eps, fscale, gscale)
        v = cache(z)
    except MlgError as exc:
        return f"the solve left the region where the objectives exist: {exc}"
    if not (np.all(v.g <= feas_tol * gscale) and all(v.f[j] <= e + feas_tol * fscale[j] for j, e in zip(bounded, eps))):
        return f"infeasible (SLSQP: {res.message})"
    if weights is None:
        mult, r = kkt_check(problem, v, z, primary, bounded, eps, fscale, gscale)
        if r > kkt_tol:
            return f"not a KKT point (stationarity residual {r:.2e}; SLSQP: {res.message})"
    else:
        mult, r = np.zeros(len(bounded)), math.nan
    return FrontPoint(problem.unscale(z), v.f.copy(), v.g.copy(), np.asarray(eps, float), mult, r, it,
                      problem.evaluations() - e0)


def dominates(a, b, tol: float = 0.0) -> bool:
    """Whether objectives a dominate b (no worse in any, better in one), beyond tol in each."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(a <= b + tol) and np.any(a < b - tol))


def non_dominated(F, tol: float = 0.0) -> np.ndarray:
    """Indices of the rows of F that no other row dominates (beyond tol), duplicates kept once."""
    F = np.asarray(F, float)
    keep = []
    for i in range(len(F)):
        if any(dominates(F[j], F[i], tol) for j in range(len(F)) if j != i):
            continue
        if any(np.all(np.abs(F[j] - F[i]) <= tol) for j in keep):
            continue
        keep.append(i)
    return np.array(keep, int)


def knee_index(Fn: np.ndarray, extremes_n: np.ndarray) -> int:
    """The row of the normalized front Fn farthest from the hyperplane through the normalized
    extreme points (on the ideal's side).  If the extreme points do not span a hyperplane (two
    coincide), the plane sum(f) = 1 stands in."""
    try:
        normal = np.linalg.solve(extremes_n, np.ones(len(extremes_n)))
    except np.linalg.LinAlgError:
        normal = np.ones(Fn.shape[1])
    if not np.all(np.isfinite(normal)) or np.linalg.norm(normal) == 0:
        normal = np.ones(Fn.shape[1])
    distance = (1.0 - Fn @ normal) / np.linalg.norm(normal)
    return int(np.argmax(distance))


def epsilon_grid(ideal, nadir, m: int, n_points: int) -> list:
    """The bounds eps on objectives 1..m-1: n_points per objective between the ideal and the
    nadir (excluded: the extreme points are those ends), in snake order so that consecutive nodes
    are neighbours."""
    axes = [np.linspace(nadir[j], ideal[j], n_points + 2)[1:-1] for j in range(1, m)]
    nodes = []
    for idx in itertools.product(*(range(n_points) for _ in axes)):
        idx = list(idx)
        for d in range(1, len(idx)):         # boustrophedon: reverse every other row
            if sum(idx[:d]) % 2 == 1:
                idx[d] = n_points - 1 - idx[d]
        nodes.append(np.array([axes[d][idx[d]] for d in range(len(axes))]))
    return nodes


def pareto_front(problem: Problem, n_points: int = 12, kkt_tol: float = 1e-4, ftol: float = FTOL,
                 progress=None) -> Front:
    """The front of ``problem`` by warm-started epsilon-constraint solves (the module's docstring):
    ``n_points`` bounds per objective after the first (a line of n_points for two objectives, an
    n_points x n_points grid for three), plus the m extreme points."""
    if n_points < 1:
        raise InputError(f"pareto_front: n_points must be at least 1, got {n_points}")
    t0, e0 = time.perf_counter(), problem.evaluations()
    m = problem.m
    try:
        v0 = problem.evaluate(problem.start)
    except MlgError as exc:
        raise InputError(f"pareto_front: the start design has no objectives: {exc}") from None
    fscale = np.maximum(np.abs(v0.f), 1e-12)
    gscale = np.maximum(np.abs(v0.g), 1.0) if len(v0.g) else np.zeros(0)
    z_start = problem.scale(problem.start)
    # 1. the extreme points (lexicographic), from the start
    extremes = []
    for i in range(m):
        first = _solve(problem, i, [], [], z_start, fscale, gscale, kkt_tol=kkt_tol, ftol=ftol)
        if isinstance(first, str):
            raise FrontError(f"pareto_front: no minimum of {problem.objectives[i]}: {first}")
        others = [j for j in range(m) if j != i]
        w = np.ones(m)
        w[i] = 0.0
        second = _solve(problem, i, [i], [first.f[i] + 1e-9 * fscale[i]], problem.scale(first.design), fscale,
                        gscale, weights=w, ftol=ftol)
        best = second if not isinstance(second, str) and np.all(second.f[others] <= first.f[others]) else first
        if best is second:          # the lexicographic point must still be a KKT point of min f_i
            _, best.kkt_residual = kkt_check(problem, problem.evaluate(best.design), problem.scale(best.design), i,
                                             [], [], fscale, gscale)
            if best.kkt_residual > kkt_tol:
                best = first
        best.kind, best.eps, best.multipliers = "extreme", np.full(m - 1, np.nan), np.full(m - 1, np.nan)
        extremes.append(best)
        if progress:
            progress()
    payoff = np.array([p.f for p in extremes])
    ideal, nadir = payoff.min(axis=0), payoff.max(axis=0)
    span = nadir - ideal
    fscale = np.where(span > 1e-12 * np.maximum(np.abs(nadir), 1.0), span, fscale)
    # 2. the grid, each node warm-started from the nearest node solved so far (the primary extreme first)
    solved, rejected = [extremes[0]], []
    bounded = list(range(1, m))
    for eps in epsilon_grid(ideal, nadir, m, n_points):
        if progress:
            progress()
        near = min(solved, key=lambda p: float(np.sum(((np.minimum(p.f[1:], nadir[1:]) - eps) / fscale[1:]) ** 2)))
        pt = _solve(problem, 0, bounded, eps, problem.scale(near.design), fscale, gscale, kkt_tol=kkt_tol,
                    ftol=ftol)
        if isinstance(pt, str):
            rejected.append(dict(eps=eps.tolist(), reason=pt))
        else:
            solved.append(pt)
    # 3. a node's optimum that another point dominates is a local one (the problem is not convex):
    # the dominating point meets that node's bounds with a smaller f_0, so it is a feasible start
    # from which the node is solved again
    tol = 1e-9 * fscale
    for k in range(1, len(solved)):
        better = [q for q in solved + extremes if dominates(q.f, solved[k].f, tol)]
        if better:
            again = _solve(problem, 0, bounded, solved[k].eps, problem.scale(min(better, key=lambda q: q.f[0]).design),
                           fscale, gscale, kkt_tol=kkt_tol, ftol=ftol)
            if not isinstance(again, str) and again.f[0] < solved[k].f[0]:
                solved[k] = again
    # 4. the non-dominated points, extremes included (a grid node may repeat an extreme point)
    cand = solved[1:] + extremes
    F = np.array([p.f for p in cand])
    keep = non_dominated(F, tol=tol)
    points = sorted((cand[i] for i in keep), key=lambda p: tuple(p.f))
    Fn, En = normalize([p.f for p in points], ideal, nadir), normalize(payoff, ideal, nadir)
    return Front(problem, points, extremes, ideal, nadir, knee_index(Fn, En), rejected,
                 problem.evaluations() - e0, time.perf_counter() - t0)


# ---------------------------------------------------------------------------- hypervolume
#: the reference point of every hypervolume, in normalized objectives (ideal 0, nadir 1): a little
#: beyond the nadir so that the extreme points count (Ishibuchi et al. 2017 suggest 1 + 1/H)
REFERENCE = 1.1


def hypervolume(F, ideal, nadir, reference: float = REFERENCE) -> float:
    """The hypervolume (pymoo's HV indicator) of the objectives F in normalized objectives
    (0 at ``ideal``, 1 at ``nadir``), to the reference point (reference, ..., reference)."""
    from pymoo.indicators.hv import HV
    F = np.asarray(F, float)
    if F.size == 0:
        return 0.0
    return float(HV(ref_point=np.full(F.shape[1], reference))(normalize(F, ideal, nadir)))


def normalize(F, ideal, nadir) -> np.ndarray:
    """Objectives scaled to 0 at ``ideal`` and 1 at ``nadir``; an objective with ideal = nadir
    (the same at every extreme point: it does not conflict with the others) is only shifted."""
    ideal, nadir = np.asarray(ideal, float), np.asarray(nadir, float)
    span = nadir - ideal
    return (np.asarray(F, float) - ideal) / np.where(span > 0, span, 1.0)
