"""Optimization of the lock spring (paper Sec. V.C, Table 3, Fig. 14) and beyond.

``optimize`` minimizes the critical unlock force F_uc subject to theta_ov0 = target (the default
design's value, within a tolerance) and the paper's bounds with SLSQP on scaled variables and
exact gradients (``evaluator.DesignEvaluator``), from several starts; ``kkt`` checks first-order
optimality.  ``constraint_scan`` is the brute-force check (a grid in (free length, attachment)
with the stiffness solved from the constraint: the equilibrium is linear in it, so the 1-D root
is one linear solve), and ``genetic_baseline`` the paper's kind of optimizer (scipy's
differential evolution, an evolutionary algorithm in the GA family, with the constraint as a
``NonlinearConstraint``).  ``tradeoff_curve`` gives the optimal F_uc for a range of lock angles.
The study that writes ``optimization.json`` is ``mlg_pin.report.optimize``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution, minimize

from ..errors import GearError, InputError
from ..model import checks
from ..units import DEG
from .evaluator import SPRING_KEYS, Counts, DesignError, DesignEvaluation, DesignEvaluator, side_stay_straightens


# ---------------------------------------------------------------------------- optimization
@dataclass
class OptimizationRun:
    """One constrained minimization (one start)."""
    start: np.ndarray
    evaluation: DesignEvaluation | None
    success: bool
    message: str
    iterations: int
    counts: Counts
    wall_time: float
    keys: tuple = SPRING_KEYS       # the design variables' JSON keys

    def as_dict(self) -> dict:
        d = dict(start=dict(zip(self.keys, map(float, self.start))),
                 success=self.success, message=self.message, iterations=self.iterations,
                 wall_time_s=self.wall_time, **self.counts.as_dict())
        if self.evaluation is not None:
            d["result"] = self.evaluation.as_dict()
        return d


@dataclass
class OptimizationResult:
    best: DesignEvaluation
    runs: list
    target: float            # rad
    tol: float               # rad
    counts: Counts
    wall_time: float
    multiplier: float = math.nan     # d F_uc* / d theta_target (N/rad), the constraint's Lagrange multiplier


def _slsqp(ev: DesignEvaluator, start, target, tol, maxiter=50, ftol=1e-10) -> OptimizationRun:
    c0, t0 = ev.counts.copy(), time.perf_counter()
    start = into_region(ev, start)      # a start outside the region is moved in (its cost counted here)
    span = ev.bounds[:, 1] - ev.bounds[:, 0]
    z0 = np.clip(ev.scale(start), 0.0, 1.0)
    fscale = [None]

    def get(z):
        e = ev.evaluate(ev.unscale(z))
        if not e.ok:
            raise DesignError(e.message, e.reason)
        if fscale[0] is None:
            fscale[0] = max(e.critical_unlock_force, 1.0)
        return e

    def f(z):
        return get(z).critical_unlock_force / fscale[0]

    def df(z):
        return get(z).grad_force * span / fscale[0]

    def c(z):      # degrees
        return np.array([(get(z).initial_overcentre_angle - target) / DEG])

    def dc(z):
        return (get(z).grad_angle * span / DEG)[None, :]

    try:
        get(z0)
        res = minimize(f, z0, jac=df, method="SLSQP", bounds=[(0.0, 1.0)] * ev.n,
                       constraints=[dict(type="eq", fun=c, jac=dc)],
                       options=dict(maxiter=maxiter, ftol=ftol))
        e = ev.evaluate(ev.unscale(np.clip(res.x, 0.0, 1.0)))
        ok = bool(e.ok and abs(e.initial_overcentre_angle - target) <= tol)
        run = OptimizationRun(np.asarray(start, float), e, ok, str(res.message), int(res.nit),
                              ev.counts - c0, time.perf_counter() - t0, ev.keys)
    except DesignError as exc:
        run = OptimizationRun(np.asarray(start, float), None, False, f"left the region: {exc}", 0,
                              ev.counts - c0, time.perf_counter() - t0, ev.keys)
    return run


def default_starts(ev: DesignEvaluator, n_starts: int, seed: int = 0) -> list:
    """The default design, then scrambled-Sobol points of the box (deterministic)."""
    from scipy.stats import qmc
    starts = [np.clip(ev.default_design, ev.bounds[:, 0], ev.bounds[:, 1])]
    if n_starts > 1:
        pts = qmc.Sobol(ev.n, scramble=True, seed=seed).random(8)[: n_starts - 1]
        starts += [ev.unscale(0.15 + 0.7 * z) for z in pts]
    return starts


def into_region(ev: DesignEvaluator, start) -> np.ndarray:
    """A start moved into the region where the design has F_uc and theta_ov0: kept if it has them;
    else moved along the segment towards the default design (or, for a geometric variable whose
    default is outside the box, the box's centre) to the last design on it that has them
    (bisection: first the cheap structural-angle check, ``evaluator.side_stay_straightens``, for
    the geometric variables, then the evaluation itself).  Unchanged if the anchor has them not
    either (the run then says why)."""
    start = np.asarray(start, float)
    d = ev.unscale(np.clip(ev.scale(start), 0.0, 1.0))     # the design the run's first evaluation solves

    def bisect(anchor, end, ok, steps):
        good, bad = 0.0, 1.0            # fractions of the way from the anchor to the end
        for _ in range(steps):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if ok(anchor + mid * (end - anchor)) else (good, mid)
        return anchor + good * (end - anchor)

    anchors = [np.clip(ev.default_design, ev.bounds[:, 0], ev.bounds[:, 1]), ev.bounds.mean(axis=1)]
    moved = False
    if ev._geometric:
        straight = lambda x: side_stay_straightens(ev._plain, ev.params(x))  # noqa: E731
        if not straight(d):
            anchor = next((a for a in anchors if straight(a)), None)
            if anchor is None:
                return start
            d, moved = bisect(anchor, d, straight, 12), True
    if ev.evaluate(d).ok:
        return d if moved else start
    anchor = next((a for a in anchors if ev.evaluate(a).ok), None)
    if anchor is None:
        return start
    return bisect(anchor, d, lambda x: ev.evaluate(x).ok, 8)


def no_optimum_message(runs, target: float, tol: float) -> str:
    """One line for an optimization where no start reached a feasible optimum: how many starts,
    and the reason of the closest one (the run that ended nearest the lock-ability target; a run
    that left the region has no end point and comes after those that have one)."""
    def distance(r):
        e = r.evaluation
        return abs(e.initial_overcentre_angle - target) if e is not None and e.ok else math.inf
    best = min(runs, key=distance)
    e = best.evaluation
    where = ""
    if e is not None and e.ok:
        where = (f", ended at theta_ov0 = {math.degrees(e.initial_overcentre_angle):.3f} deg for the target "
                 f"{math.degrees(target):.3f} +- {math.degrees(tol):.2g} deg")
    start = ", ".join(f"{k} = {v:.6g}" for k, v in zip(best.keys, best.start))
    reasons = sorted({r.message for r in runs})
    more = f" ({len(reasons) - 1} other reason{'s' if len(reasons) > 2 else ''})" if len(reasons) > 1 else \
        (" (the same for every start)" if len(runs) > 1 else "")
    return (f"no start reached a feasible optimum ({len(runs)} start{'s' if len(runs) > 1 else ''}); the closest, "
            f"from {start}{where}: {best.message}{more}")


def optimize(evaluator: DesignEvaluator | None = None, target_deg: float | None = None, tol_deg: float = 0.1,
             starts=None, n_starts: int = 4, maxiter: int = 50, seed: int = 0) -> OptimizationResult:
    """min F_uc s.t. |theta_ov0 - target| <= tol and the bounds, SLSQP with exact gradients on
    scaled variables, from ``starts`` (default: the default design + Sobol points).  The target is
    the default design's theta_ov0 unless given.  Each start after the first is solved with its own
    evaluator state (warm starts along its own path)."""
    target_deg = checks.optional_number(target_deg, "optimize: target_deg")
    tol_deg = checks.positive(tol_deg, "optimize: tol_deg")
    ev = evaluator or DesignEvaluator()
    c0, t0 = ev.counts.copy(), time.perf_counter()
    if target_deg is None:
        target = ev.evaluate(ev.default_design).raise_if_failed().initial_overcentre_angle
    else:
        target = target_deg * DEG
    tol = tol_deg * DEG
    starts = default_starts(ev, n_starts, seed) if starts is None else [np.asarray(s, float) for s in starts]
    runs = [_slsqp(ev, s, target, tol, maxiter) for s in starts]
    good = [r for r in runs if r.success]
    if not good:
        raise DesignError(no_optimum_message(runs, target, tol), "no_cusp")
    best = min(good, key=lambda r: r.evaluation.critical_unlock_force).evaluation
    out = OptimizationResult(best, runs, target, tol, ev.counts - c0, time.perf_counter() - t0)
    out.multiplier = kkt(ev, best)["multiplier"]
    return out


def kkt(ev: DesignEvaluator, e: DesignEvaluation, active_tol: float = 1e-6) -> dict:
    """First-order optimality at e: grad F_uc = mu grad theta_ov0 + bound multipliers.  On the free
    variables (not at a bound) the least-squares mu and the relative residual of
    grad F - mu grad theta; at active bounds the sign of the remaining gradient (it must push
    outwards: a minimum at a lower bound has dF - mu dtheta >= 0)."""
    z = ev.scale(e.design)
    lower, upper = z <= active_tol, z >= 1 - active_tol
    free = ~(lower | upper)
    gF, gT = e.grad_force, e.grad_angle
    span = ev.bounds[:, 1] - ev.bounds[:, 0]
    gFs, gTs = gF * span, gT * span         # per unit scaled variable
    if free.any():
        mu = float(gFs[free] @ gTs[free] / (gTs[free] @ gTs[free]))
        r = gFs - mu * gTs
        rel = float(np.linalg.norm(r[free]) / np.linalg.norm(gFs[free]))
    else:
        mu, r, rel = math.nan, gFs, 0.0
    signs_ok = bool(np.all(r[lower] >= -1e-6 * np.linalg.norm(gFs)) and np.all(r[upper] <= 1e-6 * np.linalg.norm(gFs)))
    names = ev.variables
    return dict(multiplier=mu, relative_residual=rel, active_lower=[names[i] for i in np.where(lower)[0]],
                active_upper=[names[i] for i in np.where(upper)[0]], bound_signs_ok=signs_ok,
                reduced_gradient=r.tolist(),
                # d F_uc* / d bound in physical units (N per N/m, N per m): what moving an active bound buys
                reduced_gradient_per_unit=dict(zip(names, (r / span).tolist())))


# ---------------------------------------------------------------------------- brute force
@dataclass
class Scan:
    """The brute-force grid over the lock spring's roles (``model.roles.spring``): its free length
    and lower attachment (m), the stiffness solved from the constraint at each node."""
    free_length: np.ndarray          # (n1,) m
    lower_attachment: np.ndarray     # (n2,) m
    stiffness: np.ndarray            # (n2, n1) N/m solved from the constraint (NaN if none)
    force: np.ndarray        # (n2, n1) F_uc (NaN where out of bounds or outside the region)
    angle: np.ndarray        # (n2, n1) theta_ov0 (rad) of the evaluated design
    best: DesignEvaluation | None
    counts: Counts
    wall_time: float


def k_on_constraint(ev: DesignEvaluator, free_length: float, lower_attachment: float, target: float) -> float:
    """The stiffness that puts the lock at theta_ov0 = target (rad) for this free length and lower
    attachment of the lock spring (m; its roles, ``model.roles.spring``): the
    equilibrium at a prescribed theta_ov with k free is linear in k (one linear solve); NaN if that
    equilibrium is unstable or cannot be assembled.  Counts as one equilibrium solve."""
    m = ev.model
    ik = ev.idx[0]
    if ev.variables != tuple(r.name for r in m.roles.spring):
        raise InputError(f"k_on_constraint: needs the lock spring's (stiffness, free length, lower attachment) as "
                         f"the design variables, not {', '.join(ev.variables)}")
    ev.counts.equilibrium_solves += 1
    try:
        x, pk = m.static_state(target, ev.params([ev.base[ik], free_length, lower_attachment]), free=ev.variables[0])
    except GearError:
        return math.nan
    if m.reduced_stiffness(x, pk) <= 0:
        return math.nan
    return float(pk[ik])


def constraint_scan(ev: DesignEvaluator, target: float, n_free_length: int = 10, n_attachment: int = 10,
                    tol: float = 0.1 * DEG, progress=None) -> Scan:
    """Brute force on the constraint surface: a grid in the lock spring's free length and lower
    attachment; at each node the stiffness is solved from theta_ov0 = target (the equilibrium at a
    prescribed theta_ov with the stiffness free: linear in it, so this 1-D root is exact), kept if
    inside its bounds and if the lock found from the design (Newton + scan, as for any design) is
    that equilibrium; then F_uc there.  Rows are warm-started."""
    target = checks.number(target, "constraint_scan: target (rad)")
    tol = checks.positive(tol, "constraint_scan: tol (rad)")
    c0, t0 = ev.counts.copy(), time.perf_counter()
    lengths = np.linspace(*ev.bounds[1], n_free_length)
    attachments = np.linspace(*ev.bounds[2], n_attachment)
    K = np.full((n_attachment, n_free_length), np.nan)
    Fm, Am = K.copy(), K.copy()
    best = None
    for j, attachment in enumerate(attachments):
        for i, length in enumerate(lengths if j % 2 == 0 else lengths[::-1]):
            i = i if j % 2 == 0 else n_free_length - 1 - i
            if progress:
                progress()
            k = k_on_constraint(ev, length, attachment, target)
            if not (ev.bounds[0, 0] <= k <= ev.bounds[0, 1]):      # False for NaN too
                continue
            K[j, i] = k
            e = ev.evaluate([k, length, attachment])
            if not e.ok:
                continue
            Am[j, i] = e.initial_overcentre_angle
            if abs(e.initial_overcentre_angle - target) > tol:
                continue
            Fm[j, i] = e.critical_unlock_force
            if best is None or e.critical_unlock_force < best.critical_unlock_force:
                best = e
    return Scan(lengths, attachments, K, Fm, Am, best, ev.counts - c0, time.perf_counter() - t0)


# ---------------------------------------------------------------------------- GA baseline
@dataclass
class GAResult:
    best: DesignEvaluation | None
    generations: int
    population: int
    message: str
    counts: Counts
    wall_time: float
    history: list             # best feasible F_uc after each generation (N)
    evaluations_history: list = field(default_factory=list)   # model evaluations after each generation

    def evaluations_to_reach(self, force: float):
        """Model evaluations spent when the best feasible F_uc first got to ``force`` (None: never)."""
        for f, n in zip(self.history, self.evaluations_history):
            if np.isfinite(f) and f <= force:
                return int(n)
        return None


def at_target(e: DesignEvaluation, target: float, multiplier: float) -> float:
    """F_uc of a design moved to first order onto theta_ov0 = target along the optimal trade-off
    (envelope theorem: d F* / d target = the multiplier, N/rad): F - mu (theta_ov0 - target).
    Puts designs that use the constraint's tolerance band on the same footing as one on the target."""
    return float(e.critical_unlock_force - multiplier * (e.initial_overcentre_angle - target))


def genetic_baseline(model=None, base=None, target: float | None = None, tol: float = 0.1 * DEG,
                     popsize: int = 10, maxiter: int = 20, seed: int = 0, bounds=None,
                     progress=None, variables=None) -> GAResult:
    """The paper's kind of optimizer on the same objective: scipy's differential evolution (an
    evolutionary, population-based global method, as the paper's multi-island GA), the constraint
    |theta_ov0 - target| <= tol as a NonlinearConstraint (Lampinen's feasibility rules: the cusp is
    solved only for designs that satisfy it), no gradient polish.  Its own evaluator warm-starts
    each design from the nearest one evaluated so far.  Budget: popsize * n designs per generation
    (n design variables, ``variables`` as ``DesignEvaluator``'s), ``maxiter`` generations."""
    target = checks.optional_number(target, "genetic_baseline: target (rad)")
    tol = checks.positive(tol, "genetic_baseline: tol (rad)")
    ev = DesignEvaluator(model, base, bounds=bounds, warm="nearest", variables=variables)
    c0, t0 = ev.counts.copy(), time.perf_counter()
    if target is None:
        target = ev.evaluate(ev.default_design).raise_if_failed().initial_overcentre_angle
    big = 1.0e6

    def f(z):
        e = ev.evaluate(ev.unscale(z))
        return e.critical_unlock_force if e.ok else big

    def g(z):
        try:
            return (ev.lock_angle(ev.unscale(z)) - target) / DEG
        except DesignError:
            return 1.0e3

    history, evals = [], []

    def cb(xk, convergence=None):
        e = ev.evaluate(ev.unscale(xk))
        history.append(e.critical_unlock_force if e.ok and abs(e.initial_overcentre_angle - target) <= tol
                       else math.nan)
        evals.append((ev.counts - c0).model_evaluations)
        if progress:
            progress()
        return False

    res = differential_evolution(f, [(0.0, 1.0)] * ev.n, popsize=popsize, maxiter=maxiter, seed=seed, polish=False,
                                 tol=1e-8, init="latinhypercube", callback=cb,
                                 constraints=NonlinearConstraint(g, -tol / DEG, tol / DEG), updating="immediate")
    e = ev.evaluate(ev.unscale(res.x))
    best = e if e.ok and abs(e.initial_overcentre_angle - target) <= tol else None
    return GAResult(best, int(res.nit), popsize * ev.n, str(res.message), ev.counts - c0, time.perf_counter() - t0,
                    history, evals)


# ---------------------------------------------------------------------------- beyond the paper
def tradeoff_curve(ev: DesignEvaluator, start: DesignEvaluation, angles_deg, tol_deg: float = 0.1,
                   progress=None) -> list:
    """The optimal F_uc for each lock angle theta_ov0 (deg), each optimum warm-started from the
    previous one (continuation of the optimum in the target).  ``start`` is an optimum near the
    first angle; entries are DesignEvaluations or None (no feasible optimum)."""
    angles_deg = [checks.number(a, "tradeoff_curve: angles_deg") for a in angles_deg]
    tol_deg = checks.positive(tol_deg, "tradeoff_curve: tol_deg")
    out = []
    prev = start.design
    for a in angles_deg:
        run = _slsqp(ev, prev, a * DEG, tol_deg * DEG)
        out.append(run.evaluation if run.success else None)
        if run.success:
            prev = run.evaluation.design
        if progress:
            progress()
    return out


#: the manufacturing tolerance ``sensitivity_at`` quotes per SI unit of a design variable
TOLERANCES = {"N/m": 100.0, "m": 1e-3, "rad": 0.1 * DEG, "N": 10.0, "N*m": 10.0, "kg": 0.1, "1": 0.01}


def sensitivity_at(ev: DesignEvaluator, e: DesignEvaluation, tolerances=None) -> dict:
    """How F_uc and theta_ov0 move with each variable at a design, and what a manufacturing
    tolerance costs: a +/-tolerance (by the variable's unit, ``TOLERANCES``: 100 N/m, 1 mm, ...;
    or one per variable) gives +/-|dF/dX| * tol."""
    from .evaluator import unit_suffix
    out = {}
    # the variables' SI units as key suffixes (stiffness N/m, free length m, attachment m): every
    # number of the JSON says its unit in its key
    model = getattr(ev, "model", None)
    si = ([model.description.parameters[n].si_unit for n in ev.variables] if model is not None
          else ["N/m", "m", "m"][: len(ev.variables)])          # no model: the paper's three
    var_units = [unit_suffix(u) for u in si]
    if tolerances is None:
        tolerances = [TOLERANCES.get(u, 1.0) for u in si]
    for i, n in enumerate(ev.variables):
        out[n] = dict(**{f"tolerance_{var_units[i]}": float(tolerances[i])},
                      **{f"dF_uc_d{n}_N_per_{var_units[i]}": float(e.grad_force[i])},
                      **{f"dtheta_ov0_d{n}_deg_per_{var_units[i]}": float(e.grad_angle[i] / DEG)},
                      force_change_for_tolerance_N=float(abs(e.grad_force[i]) * tolerances[i]),
                      angle_change_for_tolerance_deg=float(abs(e.grad_angle[i]) * tolerances[i] / DEG))
    return out


# ---------------------------------------------------------------------------- the whole study
