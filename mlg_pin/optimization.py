"""Optimization of the lock spring (paper Sec. V.C, Table 3, Fig. 14) and beyond.

The design is X = (k, l_u, s_l) (N/m, m, m).  For each design two numbers are computed by direct
solves, warm-started from the previous design:

* the critical unlock force F_uc(X): the cusp of the fold locus on the above branch, by Newton on
  the cusp's defining system (``mlg_pin.unlock.critical_unlock``); its gradient is exact by the
  implicit function theorem on that system (``Cusp.sensitivity``);
* the lock ability theta_ov0(X): the equilibrium at F_u = 0, M_act = 0 without stops (the lock), by
  Newton on F(x; p) = 0; its gradient by the implicit function theorem,
  d x / d p = -F_x^{-1} F_p, then d theta_ov0 / d p = grad theta_ov . d q / d p.

``optimize`` minimizes F_uc subject to theta_ov0 = target (the default design's value, within a
tolerance) and the paper's bounds with SLSQP on scaled variables, from several starts.
``constraint_scan`` is the brute-force check (a grid in (l_u, s_l) with k solved from the
constraint: the equilibrium is linear in k, so the 1-D root is one linear solve), and
``genetic_baseline`` the paper's kind of optimizer (scipy's differential evolution, an
evolutionary algorithm in the GA family, with the constraint as a ``NonlinearConstraint``).
``tradeoff_curve`` gives the optimal F_uc for a range of lock angles and ``run_optimize`` does it all
and writes ``optimization.json`` and the figures.
"""
from __future__ import annotations

import copy
import json
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution, minimize

from .branches import DEG, structural_angle
from .cycle import initial_equilibrium
from .errors import GearError
from .unlock import critical_unlock
from .atomic import save_figure, write_text

#: the design variables, in this order everywhere (SI: N/m, m, m)
VARIABLES = ("k", "l_u", "s_l")
#: the paper's bounds (Sec. V.C): k 2-8 kN/m, l_u 0.2-0.5 m, s_l 0.05-0.4 m
PAPER_BOUNDS = ((2000.0, 8000.0), (0.2, 0.5), (0.05, 0.4))
#: the paper's Table 3 (the same numbers as ``mlg_pin.analysis.PAPER``, in the JSON's layout)
PAPER_TABLE3 = dict(
    default=dict(k_N_per_m=6000.0, free_length_m=0.34, s_l_m=0.225, initial_overcentre_angle_deg=-45.0,
                 critical_unlock_force_N=4227.0),
    optimum=dict(k_N_per_m=4820.0, free_length_m=0.25, s_l_m=0.102, initial_overcentre_angle_deg=-45.2,
                 critical_unlock_force_N=2664.0),
    reduction_percent=-37.0,
)


class DesignError(GearError):
    """A design where F_uc or theta_ov0 does not exist (no cusp near it, or the spring no longer
    locks the gear); ``reason`` is one of ``DesignEvaluation.REASONS``."""

    def __init__(self, message: str, reason: str = "no_cusp"):
        super().__init__(message)
        self.reason = reason


@dataclass
class DesignEvaluation:
    """F_uc and theta_ov0 of one design, with their exact gradients w.r.t. (k, l_u, s_l).

    ``ok`` False means the design left the region where the quantities exist: ``reason`` says
    which (``"no_lock"``: no stable lock at F_u = 0, M_act = 0; ``"no_cusp"``: no cusp of the fold
    locus on the above branch) and ``message`` how; the numbers are then NaN."""

    REASONS = ("no_lock", "no_cusp", "invalid_parameters")

    design: np.ndarray
    ok: bool
    reason: str = ""
    message: str = ""
    critical_unlock_force: float = math.nan      # N
    critical_unlock_angle: float = math.nan      # rad
    initial_overcentre_angle: float = math.nan   # rad
    grad_force: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))   # N per (N/m, m, m)
    grad_angle: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))   # rad per (N/m, m, m)
    grad_cusp_angle: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))  # rad per unit
    lock_x: np.ndarray | None = None
    lock_dx: np.ndarray | None = None        # d lock_x / d design (nx, 3)
    cusp_x: np.ndarray | None = None
    cusp_p: np.ndarray | None = None

    def raise_if_failed(self) -> "DesignEvaluation":
        if not self.ok:
            raise DesignError(self.message, self.reason)
        return self

    def as_dict(self) -> dict:
        k, l_u, s_l = map(float, self.design)
        d = dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l, ok=bool(self.ok))
        if self.ok:
            d.update(initial_overcentre_angle_deg=math.degrees(self.initial_overcentre_angle),
                     critical_unlock_force_N=float(self.critical_unlock_force),
                     critical_unlock_angle_deg=math.degrees(self.critical_unlock_angle))
        else:
            d.update(reason=self.reason, message=self.message)
        return d


@dataclass
class Counts:
    """Model evaluations: direct solves and the residual / Jacobian evaluations inside them."""

    cusp_solves: int = 0
    equilibrium_solves: int = 0
    cold_starts: int = 0            # solves that needed a scan for their start (no usable warm start)
    designs: int = 0                # distinct designs evaluated
    failures: int = 0
    residual_evals: int = 0
    jacobian_evals: int = 0

    @property
    def model_evaluations(self) -> int:
        return self.cusp_solves + self.equilibrium_solves

    def as_dict(self) -> dict:
        return dict(model_evaluations=self.model_evaluations, cusp_solves=self.cusp_solves,
                    equilibrium_solves=self.equilibrium_solves, cold_starts=self.cold_starts,
                    designs=self.designs, failures=self.failures, residual_evals=self.residual_evals,
                    jacobian_evals=self.jacobian_evals)

    def __sub__(self, other: "Counts") -> "Counts":
        return Counts(*(getattr(self, f) - getattr(other, f) for f in
                        ("cusp_solves", "equilibrium_solves", "cold_starts", "designs", "failures",
                         "residual_evals", "jacobian_evals")))

    def copy(self) -> "Counts":
        return copy.copy(self)


def _counting_model(model, counts: Counts):
    """A shallow copy of the model whose residual / Jacobian evaluations are counted (the model
    given is left untouched).  A ``Gear`` funnels every evaluation through ``_evaluate``."""
    m = copy.copy(model)
    if hasattr(type(model), "_evaluate"):
        raw = type(model)._evaluate.__get__(m)

        def _evaluate(x, p, jacobian):
            if jacobian:
                counts.jacobian_evals += 1
            else:
                counts.residual_evals += 1
            return raw(x, p, jacobian)
        m._evaluate = _evaluate
    else:                                          # any model with the common interface
        res, jac = model.residual, model.jacobian
        raj = getattr(model, "residual_and_jacobian", None)

        def residual(x, p):
            counts.residual_evals += 1
            return res(x, p)

        def jacobian(x, p):
            counts.jacobian_evals += 1
            return jac(x, p)
        m.residual, m.jacobian = residual, jacobian
        if raj is not None:
            def residual_and_jacobian(x, p):
                counts.jacobian_evals += 1
                return raj(x, p)
            m.residual_and_jacobian = residual_and_jacobian
    return m


class DesignEvaluator:
    """F_uc(X) and theta_ov0(X) with exact gradients, by direct solves warm-started from earlier designs.

    ``warm="previous"`` starts each solve from the last successful design (for paths: SLSQP, the
    trade-off curve, scan rows); ``warm="nearest"`` from the nearest successful design evaluated so
    far, in scaled variables (for population methods).  A failed warm start is retried from a coarse
    scan (cold start) before the design is declared outside the region (``ok=False``).  Results are
    cached per design; ``counts`` has the model evaluations."""

    def __init__(self, model=None, base: np.ndarray | None = None, bounds=PAPER_BOUNDS, warm: str = "previous",
                 theta_s: float | None = None):
        from .gear import Gear
        model = Gear.load() if model is None else model
        self.counts = Counts()
        self.model = _counting_model(model, self.counts)
        self.base = self.model.parameter_vector(base=base, F_u=0.0, M_act=0.0)
        self.idx = [self.model.param_index(n) for n in VARIABLES]
        self.iF, self.iM = self.model.param_index("F_u"), self.model.param_index("M_act")
        self.bounds = np.array(bounds, float)
        if warm not in ("previous", "nearest"):
            raise ValueError("warm must be 'previous' or 'nearest'")
        self.warm = warm
        self.theta_s = structural_angle(self.model) if theta_s is None else theta_s
        self._cache: dict[bytes, DesignEvaluation] = {}
        self._good: list[DesignEvaluation] = []
        self._locks: list = []          # (design, lock x, dx/d design, theta_ov0) of every lock solved
        self._grad_theta = np.concatenate([self.model.overcentre_gradient(),
                                           np.zeros(self.model.nx - self.model.nq)])

    # ------------------------------------------------------------------ helpers
    @property
    def default_design(self) -> np.ndarray:
        return self.base[self.idx].copy()

    def scale(self, design) -> np.ndarray:
        lo, hi = self.bounds.T
        return (np.asarray(design, float) - lo) / (hi - lo)

    def unscale(self, z) -> np.ndarray:
        lo, hi = self.bounds.T
        return lo + np.asarray(z, float) * (hi - lo)

    def params(self, design, **overrides) -> np.ndarray:
        p = self.base.copy()
        p[self.idx] = np.asarray(design, float)
        for n, v in overrides.items():
            p[self.model.param_index(n)] = v
        return p

    def _start(self, design):
        if not self._good:
            return None
        if self.warm == "previous":
            return self._good[-1]
        z = self.scale(design)
        zs = np.array([self.scale(e.design) for e in self._good])
        return self._good[int(np.argmin(np.linalg.norm(zs - z, axis=1)))]

    # ------------------------------------------------------------------ the two solves
    def _lock(self, p, start=None):
        """The lock at F_u = 0, M_act = 0: Newton from the nearest (or previous) lock solved so far,
        predicted to first order with its IFT tangent, else the scan of ``initial_equilibrium``.
        Returns (x, dx/d design)."""
        m = self.model
        design = p[self.idx]
        near = None
        if self._locks:
            if self.warm == "previous":
                near = self._locks[-1]
            else:
                zs = np.array([self.scale(d) for d, *_ in self._locks])
                near = self._locks[int(np.argmin(np.linalg.norm(zs - self.scale(design), axis=1)))]
        x = None
        if near is not None:
            d0, x0, dx0, th0 = near
            self.counts.equilibrium_solves += 1
            try:
                xg = m.solve_equilibrium(x0 + dx0 @ (design - d0), p, tol=1e-11)
                th = m.overcentre_angle(xg)
                if th < -self.theta_s and m.reduced_stiffness(xg, p) > 0 and abs(th - th0) < 30 * DEG:
                    x = xg
            except (GearError, np.linalg.LinAlgError):
                pass
        if x is None:
            self.counts.equilibrium_solves += 1
            self.counts.cold_starts += 1
            try:
                x, _ = initial_equilibrium(m, p, self.theta_s)
                x = m.solve_equilibrium(x, p, tol=1e-11)
            except (GearError, ValueError, np.linalg.LinAlgError) as exc:
                raise DesignError(f"the spring no longer locks the gear ({exc})", "no_lock") from None
        dx = self.lock_tangent(x, p)
        self._locks.append((design.copy(), x, dx, m.overcentre_angle(x)))
        if len(self._locks) > 4000:
            del self._locks[: 1000]
        return x, dx

    def _valid_cusp(self, cu, start) -> bool:
        ok = (np.isfinite(cu.critical_unlock_force) and cu.critical_unlock_force > 0
              and cu.critical_unlock_angle > self.theta_s and all(n in cu.sensitivity for n in VARIABLES))
        if ok and start is not None:       # the same cusp as the start's, not another one
            ok = abs(cu.critical_unlock_angle - start.critical_unlock_angle) < 20 * DEG
        return bool(ok)

    def _cusp(self, p, start):
        m = self.model
        if start is not None:
            self.counts.cusp_solves += 1
            try:
                # first-order prediction of the cusp (IFT sensitivities of the start), put on the
                # equilibrium manifold of the new design at the predicted force and angle
                dd = p[self.idx] - start.design
                Fp = start.critical_unlock_force + float(start.grad_force @ dd)
                thp = start.critical_unlock_angle + float(start.grad_cusp_angle @ dd)
                if not (np.isfinite(Fp) and np.isfinite(thp)) or Fp <= 0:
                    raise DesignError("bad prediction")
                try:
                    gx, gp = m.static_state(thp, m.parameter_vector(base=p, F_u=Fp), free="M_act",
                                            seed=start.cusp_x[: m.nq])
                except GearError:
                    gp = p.copy()
                    gp[[self.iF, self.iM]] = start.cusp_p[[self.iF, self.iM]]
                    gx = start.cusp_x
                cu = critical_unlock(m, p, guess=(gx, gp), theta_s=self.theta_s)
                if self._valid_cusp(cu, start):
                    return cu
            except (GearError, ValueError, np.linalg.LinAlgError):
                pass
        self.counts.cusp_solves += 1
        self.counts.cold_starts += 1
        try:
            cu = critical_unlock(m, p, theta_s=self.theta_s)
        except (GearError, ValueError, TypeError, np.linalg.LinAlgError) as exc:
            raise DesignError(f"no cusp on the above branch ({exc})", "no_cusp") from None
        if not self._valid_cusp(cu, None):
            raise DesignError(f"the cusp solve ended at F_u = {cu.critical_unlock_force:.6g} N, theta_ov = "
                              f"{math.degrees(cu.critical_unlock_angle):.4g} deg: not a cusp on the above "
                              f"branch", "no_cusp")
        return cu

    def lock_tangent(self, x, p) -> np.ndarray:
        """d x / d(k, l_u, s_l) at the lock (x, p): implicit function theorem, -F_x^{-1} F_p."""
        Jx, Jp = self.model.jacobian(x, p)
        return -np.linalg.solve(Jx, Jp[:, self.idx])

    def angle_gradient(self, x, p) -> np.ndarray:
        """d theta_ov0 / d(k, l_u, s_l) at the lock (x, p): grad theta_ov . d q / d p."""
        return self._grad_theta @ self.lock_tangent(x, p)

    # ------------------------------------------------------------------ public
    def evaluate(self, design) -> DesignEvaluation:
        """The design's F_uc and theta_ov0 with gradients; ``ok=False`` (never garbage) outside."""
        design = np.array(design, float).reshape(3)
        key = design.tobytes()
        if key in self._cache:
            return self._cache[key]
        self.counts.designs += 1
        try:
            p = self.model.parameter_vector(base=self.params(design))
        except GearError as exc:
            ev = DesignEvaluation(design, False, "invalid_parameters", str(exc))
            self.counts.failures += 1
            self._cache[key] = ev
            return ev
        start = self._start(design)
        try:
            x, dx = self._lock(p)
            th0 = self.model.overcentre_angle(x)
            gth = self._grad_theta @ dx
            cu = self._cusp(p, start)
            ev = DesignEvaluation(design, True, critical_unlock_force=cu.critical_unlock_force,
                                  critical_unlock_angle=cu.critical_unlock_angle, initial_overcentre_angle=th0,
                                  grad_force=np.array([cu.sensitivity[n] for n in VARIABLES]),
                                  grad_angle=gth, lock_x=x, lock_dx=dx, cusp_x=cu.x, cusp_p=cu.p,
                                  grad_cusp_angle=np.array([cu.angle_sensitivity.get(n, 0.0) for n in VARIABLES]))
            self._good.append(ev)
        except DesignError as exc:
            ev = DesignEvaluation(design, False, exc.reason, str(exc))
            self.counts.failures += 1
        self._cache[key] = ev
        return ev

    def cusp(self, design):
        """The cusp alone (``mlg_pin.unlock.Cusp``) of a design, warm-started like ``evaluate``;
        raises DesignError(reason="no_cusp") where there is no cusp with a positive force."""
        design = np.array(design, float).reshape(3)
        return self._cusp(self.model.parameter_vector(base=self.params(design)), self._start(design))

    def __call__(self, design) -> DesignEvaluation:
        return self.evaluate(design)

    def lock_angle(self, design) -> float:
        """theta_ov0 (rad) only: one equilibrium solve, no cusp (for constraint checks)."""
        design = np.array(design, float).reshape(3)
        key = design.tobytes()
        if key in self._cache:
            ev = self._cache[key]
            if ev.ok:
                return ev.initial_overcentre_angle
            if ev.reason != "no_cusp":
                raise DesignError(ev.message, ev.reason)
        p = self.model.parameter_vector(base=self.params(design))
        x, _ = self._lock(p)
        return self.model.overcentre_angle(x)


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

    def as_dict(self) -> dict:
        d = dict(start=dict(zip(("k_N_per_m", "free_length_m", "s_l_m"), map(float, self.start))),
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
        res = minimize(f, z0, jac=df, method="SLSQP", bounds=[(0.0, 1.0)] * 3,
                       constraints=[dict(type="eq", fun=c, jac=dc)],
                       options=dict(maxiter=maxiter, ftol=ftol))
        e = ev.evaluate(ev.unscale(np.clip(res.x, 0.0, 1.0)))
        ok = bool(e.ok and abs(e.initial_overcentre_angle - target) <= tol)
        run = OptimizationRun(np.asarray(start, float), e, ok, str(res.message), int(res.nit),
                              ev.counts - c0, time.perf_counter() - t0)
    except DesignError as exc:
        run = OptimizationRun(np.asarray(start, float), None, False, f"left the region: {exc}", 0,
                              ev.counts - c0, time.perf_counter() - t0)
    return run


def default_starts(ev: DesignEvaluator, n_starts: int, seed: int = 0) -> list:
    """The default design, then scrambled-Sobol points of the box (deterministic)."""
    from scipy.stats import qmc
    starts = [np.clip(ev.default_design, ev.bounds[:, 0], ev.bounds[:, 1])]
    if n_starts > 1:
        pts = qmc.Sobol(3, scramble=True, seed=seed).random(8)[: n_starts - 1]
        starts += [ev.unscale(0.15 + 0.7 * z) for z in pts]
    return starts


def optimize(evaluator: DesignEvaluator | None = None, target_deg: float | None = None, tol_deg: float = 0.1,
             starts=None, n_starts: int = 4, maxiter: int = 50, seed: int = 0) -> OptimizationResult:
    """min F_uc s.t. |theta_ov0 - target| <= tol and the bounds, SLSQP with exact gradients on
    scaled variables, from ``starts`` (default: the default design + Sobol points).  The target is
    the default design's theta_ov0 unless given.  Each start after the first is solved with its own
    evaluator state (warm starts along its own path)."""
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
        raise DesignError("no start reached a feasible optimum: " + "; ".join(r.message for r in runs),
                          "no_cusp")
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
    return dict(multiplier=mu, relative_residual=rel, active_lower=[VARIABLES[i] for i in np.where(lower)[0]],
                active_upper=[VARIABLES[i] for i in np.where(upper)[0]], bound_signs_ok=signs_ok,
                reduced_gradient=r.tolist(),
                # d F_uc* / d bound in physical units (N per N/m, N per m): what moving an active bound buys
                reduced_gradient_per_unit=dict(zip(VARIABLES, (r / span).tolist())))


# ---------------------------------------------------------------------------- brute force
@dataclass
class Scan:
    l_u: np.ndarray          # (n1,)
    s_l: np.ndarray          # (n2,)
    k: np.ndarray            # (n2, n1) k solved from the constraint (NaN if none)
    force: np.ndarray        # (n2, n1) F_uc (NaN where out of bounds or outside the region)
    angle: np.ndarray        # (n2, n1) theta_ov0 (rad) of the evaluated design
    best: DesignEvaluation | None
    counts: Counts
    wall_time: float


def k_on_constraint(ev: DesignEvaluator, l_u: float, s_l: float, target: float) -> float:
    """The stiffness that puts the lock at theta_ov0 = target (rad) for this (l_u, s_l): the
    equilibrium at a prescribed theta_ov with k free is linear in k (one linear solve); NaN if that
    equilibrium is unstable or cannot be assembled.  Counts as one equilibrium solve."""
    m = ev.model
    ik = m.param_index("k")
    ev.counts.equilibrium_solves += 1
    try:
        x, pk = m.static_state(target, ev.params([ev.base[ik], l_u, s_l]), free="k")
    except GearError:
        return math.nan
    if m.reduced_stiffness(x, pk) <= 0:
        return math.nan
    return float(pk[ik])


def constraint_scan(ev: DesignEvaluator, target: float, n_lu: int = 10, n_sl: int = 10, tol: float = 0.1 * DEG,
                    progress=None) -> Scan:
    """Brute force on the constraint surface: a grid in (l_u, s_l); at each node k is solved from
    theta_ov0 = target (the equilibrium at a prescribed theta_ov with k free: linear in k, so this
    1-D root is exact), kept if inside the k bounds and if the lock found from the design (Newton +
    scan, as for any design) is that equilibrium; then F_uc there.  Rows are warm-started."""
    c0, t0 = ev.counts.copy(), time.perf_counter()
    lus = np.linspace(*ev.bounds[1], n_lu)
    sls = np.linspace(*ev.bounds[2], n_sl)
    K = np.full((n_sl, n_lu), np.nan)
    Fm, Am = K.copy(), K.copy()
    best = None
    for j, sl in enumerate(sls):
        for i, lu in enumerate(lus if j % 2 == 0 else lus[::-1]):
            i = i if j % 2 == 0 else n_lu - 1 - i
            if progress:
                progress()
            k = k_on_constraint(ev, lu, sl, target)
            if not (ev.bounds[0, 0] <= k <= ev.bounds[0, 1]):      # False for NaN too
                continue
            K[j, i] = k
            e = ev.evaluate([k, lu, sl])
            if not e.ok:
                continue
            Am[j, i] = e.initial_overcentre_angle
            if abs(e.initial_overcentre_angle - target) > tol:
                continue
            Fm[j, i] = e.critical_unlock_force
            if best is None or e.critical_unlock_force < best.critical_unlock_force:
                best = e
    return Scan(lus, sls, K, Fm, Am, best, ev.counts - c0, time.perf_counter() - t0)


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
                     popsize: int = 10, maxiter: int = 20, seed: int = 0, bounds=PAPER_BOUNDS,
                     progress=None) -> GAResult:
    """The paper's kind of optimizer on the same objective: scipy's differential evolution (an
    evolutionary, population-based global method, as the paper's multi-island GA), the constraint
    |theta_ov0 - target| <= tol as a NonlinearConstraint (Lampinen's feasibility rules: the cusp is
    solved only for designs that satisfy it), no gradient polish.  Its own evaluator warm-starts
    each design from the nearest one evaluated so far.  Budget: popsize * 3 designs per generation,
    ``maxiter`` generations."""
    ev = DesignEvaluator(model, base, bounds=bounds, warm="nearest")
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

    res = differential_evolution(f, [(0.0, 1.0)] * 3, popsize=popsize, maxiter=maxiter, seed=seed, polish=False,
                                 tol=1e-8, init="latinhypercube", callback=cb,
                                 constraints=NonlinearConstraint(g, -tol / DEG, tol / DEG), updating="immediate")
    e = ev.evaluate(ev.unscale(res.x))
    best = e if e.ok and abs(e.initial_overcentre_angle - target) <= tol else None
    return GAResult(best, int(res.nit), popsize * 3, str(res.message), ev.counts - c0, time.perf_counter() - t0,
                    history, evals)


# ---------------------------------------------------------------------------- beyond the paper
def tradeoff_curve(ev: DesignEvaluator, start: DesignEvaluation, angles_deg, tol_deg: float = 0.1,
                   progress=None) -> list:
    """The optimal F_uc for each lock angle theta_ov0 (deg), each optimum warm-started from the
    previous one (continuation of the optimum in the target).  ``start`` is an optimum near the
    first angle; entries are DesignEvaluations or None (no feasible optimum)."""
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


def sensitivity_at(ev: DesignEvaluator, e: DesignEvaluation, tolerances=(100.0, 1e-3, 1e-3)) -> dict:
    """How F_uc and theta_ov0 move with each variable at a design, and what a manufacturing
    tolerance costs: a +/-tolerance (100 N/m, 1 mm, 1 mm by default) gives +/-|dF/dX| * tol."""
    out = {}
    units = ("N_per_N_per_m", "N_per_m", "N_per_m")
    for i, n in enumerate(VARIABLES):
        out[n] = dict(tolerance=float(tolerances[i]),
                      **{f"dF_uc_d{n}_{units[i]}": float(e.grad_force[i])},
                      **{f"dtheta_ov0_d{n}_deg_per_unit": float(e.grad_angle[i] / DEG)},
                      force_change_for_tolerance_N=float(abs(e.grad_force[i]) * tolerances[i]),
                      angle_change_for_tolerance_deg=float(abs(e.grad_angle[i]) * tolerances[i] / DEG))
    return out


# ---------------------------------------------------------------------------- the whole study
def _row(e: DesignEvaluation) -> dict:
    k, l_u, s_l = map(float, e.design)
    return dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l,
                initial_overcentre_angle_deg=math.degrees(e.initial_overcentre_angle),
                critical_unlock_force_N=float(e.critical_unlock_force),
                critical_unlock_angle_deg=math.degrees(e.critical_unlock_angle))


def _clean(obj):
    """JSON-safe: numpy scalars/arrays to Python, NaN/inf to None (strict JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _figures(out_dir: str, result: dict, scan: Scan, opt: DesignEvaluation, ga: DesignEvaluation | None) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = {}
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.8))
    labels, colors = ["default (model)", "optimum (SLSQP)"], ["C0", "C2"]
    vals = [result["default"]["critical_unlock_force_N"], result["optimum"]["critical_unlock_force_N"]]
    if result["baseline_ga"].get("critical_unlock_force_N") is not None:
        labels.append("GA baseline")
        vals.append(result["baseline_ga"]["critical_unlock_force_N"])
        colors.append("C1")
    labels += ["paper default", "paper optimum"]
    vals += [PAPER_TABLE3["default"]["critical_unlock_force_N"], PAPER_TABLE3["optimum"]["critical_unlock_force_N"]]
    colors += ["0.6", "0.35"]
    a1.bar(range(len(vals)), np.array(vals) / 1e3, color=colors)
    for i, v in enumerate(vals):
        a1.text(i, v / 1e3 + 0.05, f"{v / 1e3:.3f}", ha="center")
    a1.set_xticks(range(len(vals)), labels, rotation=20, ha="right")
    a1.set_ylabel("critical unlock force F_uc (kN)")
    a1.set_title("Critical unlock force (cf. paper Fig. 14)")
    if scan is not None:
        F = np.ma.masked_invalid(scan.force / 1e3)
        cs = a2.pcolormesh(scan.l_u, scan.s_l, F, shading="nearest", cmap="viridis")
        fig.colorbar(cs, ax=a2, label="F_uc on the constraint surface (kN)")
        a2.plot(opt.design[1], opt.design[2], "r*", ms=16, label="optimum (SLSQP)")
        if ga is not None:
            a2.plot(ga.design[1], ga.design[2], "o", mfc="none", mec="orange", ms=12, mew=2, label="GA")
        if scan.best is not None:
            a2.plot(scan.best.design[1], scan.best.design[2], "ws", mfc="none", ms=12, mew=2, label="scan best")
        a2.plot(PAPER_TABLE3["optimum"]["free_length_m"], PAPER_TABLE3["optimum"]["s_l_m"], "kx", ms=10,
                label="paper optimum")
        a2.plot(result["default"]["free_length_m"], result["default"]["s_l_m"], "b^", ms=10, label="default")
        a2.set_xlabel("free length l_u (m)")
        a2.set_ylabel("spring attachment s_l (m)")
        a2.set_title(f"theta_ov0 = {result['target_initial_overcentre_angle_deg']:.2f} deg, k from the constraint")
        a2.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    paths["figure"] = os.path.join(out_dir, "optimization.png")
    save_figure(fig, paths["figure"], dpi=130)
    plt.close(fig)

    pts = [t for t in result["tradeoff"]]
    if pts:
        fig, (b1, b2) = plt.subplots(1, 2, figsize=(11, 4.2))
        th = [t["initial_overcentre_angle_deg"] for t in pts]
        b1.plot(th, [t["critical_unlock_force_N"] / 1e3 for t in pts], "o-")
        b1.plot(result["optimum"]["initial_overcentre_angle_deg"], result["optimum"]["critical_unlock_force_N"] / 1e3,
                "r*", ms=14, label="optimum at the default lock angle")
        b1.plot(result["default"]["initial_overcentre_angle_deg"], result["default"]["critical_unlock_force_N"] / 1e3,
                "b^", ms=10, label="default design")
        b1.set_xlabel("lock ability theta_ov0 (deg)")
        b1.set_ylabel("minimal critical unlock force (kN)")
        b1.invert_xaxis()
        b1.legend(fontsize=8)
        b1.set_title("Trade-off: lock angle vs unlock force")
        b2.plot(th, [t["k_N_per_m"] / 1e3 for t in pts], "o-", label="k (kN/m)")
        b2.plot(th, [t["free_length_m"] * 10 for t in pts], "s-", label="l_u (dm)")
        b2.plot(th, [t["s_l_m"] * 10 for t in pts], "^-", label="s_l (dm)")
        b2.set_xlabel("lock ability theta_ov0 (deg)")
        b2.invert_xaxis()
        b2.legend(fontsize=8)
        b2.set_title("Optimal design along the curve")
        fig.tight_layout()
        paths["tradeoff_figure"] = os.path.join(out_dir, "optimization_tradeoff.png")
        save_figure(fig, paths["tradeoff_figure"], dpi=130)
        plt.close(fig)
    return paths


def run_optimize(out_dir: str, urdf: str | None = None, progress: bool = True, quick: bool = False) -> dict:
    """The whole optimization study; writes ``out_dir/optimization.json`` and two PNGs, returns the dict.

    Full: SLSQP from 4 starts, a 10 x 10 constraint scan, the GA baseline (popsize 10, i.e. 30 designs
    per generation, 40 generations), the trade-off curve -30..-60 deg in 5 deg steps.  ``quick``: 2
    starts, a 5 x 5 scan, GA 18 designs x 8 generations, 3 trade-off points."""
    from tqdm.auto import tqdm

    from .gear import Gear

    t_all = time.perf_counter()
    model = Gear.load(urdf)
    cfg = dict(n_starts=2, scan=(5, 5), ga=(6, 8), angles=(-40.0, -45.0, -50.0)) if quick else \
        dict(n_starts=4, scan=(10, 10), ga=(10, 40), angles=tuple(np.arange(-30.0, -60.01, -5.0)))
    n_scan = cfg["scan"][0] * cfg["scan"][1]
    total = 2 + n_scan + cfg["ga"][1] + len(cfg["angles"]) + 1
    bar = tqdm(total=total, desc="optimize", disable=not progress, unit="step")

    def step(msg=None):
        if msg:
            bar.set_postfix_str(msg)
        bar.update(1)

    ev = DesignEvaluator(model)
    bar.set_postfix_str("default design")
    default = ev.evaluate(ev.default_design).raise_if_failed()
    target = default.initial_overcentre_angle
    tol = 0.1 * DEG
    step("gradient optimizer (SLSQP)")
    opt_ev = DesignEvaluator(model, theta_s=ev.theta_s)
    c0 = time.perf_counter()
    opt = optimize(opt_ev, target / DEG, 0.1, n_starts=cfg["n_starts"])
    opt_time = time.perf_counter() - c0
    first = opt.runs[0]
    step("constraint scan")
    scan_ev = DesignEvaluator(model, theta_s=ev.theta_s)
    scan = constraint_scan(scan_ev, target, cfg["scan"][0], cfg["scan"][1], tol, progress=lambda: bar.update(1))
    bar.set_postfix_str("GA baseline")
    ga = genetic_baseline(model, None, target, tol, popsize=cfg["ga"][0], maxiter=cfg["ga"][1],
                          progress=lambda: bar.update(1))
    bar.set_postfix_str("trade-off curve")
    tr_ev = DesignEvaluator(model, theta_s=ev.theta_s)
    tr_ev.evaluate(opt.best.design)
    curve = tradeoff_curve(tr_ev, opt.best, cfg["angles"], progress=lambda: bar.update(1))
    best = opt.best
    kk = kkt(opt_ev, best)
    # the paper's designs in this model: as given, and with the paper's (l_u, s_l) but k from the constraint
    pe = DesignEvaluator(model, theta_s=ev.theta_s)
    pd = PAPER_TABLE3["optimum"]
    paper_opt = pe.evaluate([pd["k_N_per_m"], pd["free_length_m"], pd["s_l_m"]])
    k_c = k_on_constraint(pe, pd["free_length_m"], pd["s_l_m"], target)
    paper_on_c = pe.evaluate([k_c, pd["free_length_m"], pd["s_l_m"]]) if np.isfinite(k_c) else None
    result = dict(
        model=os.path.abspath(urdf) if urdf else "bundled urdf/mlg.urdf",
        quick=bool(quick),
        variables=list(VARIABLES),
        bounds=dict(k_N_per_m=list(PAPER_BOUNDS[0]), free_length_m=list(PAPER_BOUNDS[1]), s_l_m=list(PAPER_BOUNDS[2])),
        target_initial_overcentre_angle_deg=target / DEG,
        constraint_tolerance_deg=0.1,
        default=_row(default),
        optimum=_row(best),
        reduction_percent=100.0 * (best.critical_unlock_force / default.critical_unlock_force - 1.0),
        model_evaluations=opt.counts.model_evaluations,
        wall_time_s=opt_time,
        evaluations=opt.counts.as_dict(),
        gradient_single_start=dict(model_evaluations=first.counts.model_evaluations, wall_time_s=first.wall_time,
                                   iterations=first.iterations, **(_row(first.evaluation) if first.evaluation else {})),
        starts=[r.as_dict() for r in opt.runs],
        # multi-start confidence: how far the successful starts' optima are from the best
        starts_spread_percent=float(100.0 * (max(r.evaluation.critical_unlock_force for r in opt.runs if r.success)
                                             / best.critical_unlock_force - 1.0)),
        starts_succeeded=sum(r.success for r in opt.runs),
        kkt=kk,
        baseline_ga=dict(**(_row(ga.best) if ga.best is not None else dict(critical_unlock_force_N=None)),
                         model_evaluations=ga.counts.model_evaluations, wall_time_s=ga.wall_time,
                         generations=ga.generations, population=ga.population, message=ga.message,
                         evaluations=ga.counts.as_dict(), best_per_generation_N=ga.history,
                         model_evaluations_per_generation=ga.evaluations_history,
                         evaluations_to_within_1_percent=ga.evaluations_to_reach(1.01 * best.critical_unlock_force),
                         gap_to_optimum_percent=(
                             100.0 * (ga.best.critical_unlock_force / best.critical_unlock_force - 1)
                             if ga.best is not None else None),
                         # the GA may use the +/- tol band of the constraint, SLSQP sits on the target:
                         # compare at the same lock angle with the envelope theorem, F - mu (theta - target)
                         critical_unlock_force_at_target_N=(
                             at_target(ga.best, target, kk["multiplier"]) if ga.best is not None else None)),
        scan_best_critical_unlock_force_N=float(scan.best.critical_unlock_force) if scan.best else None,
        scan=dict(grid=[len(scan.l_u), len(scan.s_l)], best=_row(scan.best) if scan.best else None,
                  feasible_nodes=int(np.isfinite(scan.force).sum()), model_evaluations=scan.counts.model_evaluations,
                  wall_time_s=scan.wall_time,
                  optimum_vs_scan_percent=(100.0 * (best.critical_unlock_force / scan.best.critical_unlock_force - 1)
                                           if scan.best else None)),
        tradeoff=[_row(e) for e in curve if e is not None],
        tradeoff_infeasible_deg=[float(a) for a, e in zip(cfg["angles"], curve) if e is None],
        # envelope theorem: d F_uc* / d target = the constraint's multiplier (N per degree)
        lagrange_multiplier_N_per_deg=float(kk["multiplier"]) * DEG,
        sensitivity=sensitivity_at(opt_ev, best),
        paper=PAPER_TABLE3,
        paper_optimum_in_model=_row(paper_opt) if paper_opt.ok else paper_opt.as_dict(),
        paper_lu_sl_with_k_from_constraint=(_row(paper_on_c) if paper_on_c is not None and paper_on_c.ok
                                            else None),
    )
    os.makedirs(out_dir, exist_ok=True)
    result["figures"] = _figures(out_dir, result, scan, best, ga.best)
    result["total_wall_time_s"] = time.perf_counter() - t_all
    result = _clean(result)
    write_text(os.path.join(out_dir, "optimization.json"),
                       json.dumps(result, indent=2, allow_nan=False) + "\n")
    step("done")
    bar.close()
    return result


def print_optimization(result: dict) -> None:
    """A short summary of ``run_optimize``'s result."""
    def line(name, r, extra=""):
        if r is None or r.get("critical_unlock_force_N") is None:
            print(f"  {name:<16} (none feasible){extra}")
            return
        print(f"  {name:<16} k {r['k_N_per_m'] / 1e3:6.3f} kN/m  l_u {r['free_length_m']:.4f} m  "
              f"s_l {r['s_l_m']:.4f} m  theta_ov0 {r['initial_overcentre_angle_deg']:7.2f} deg  "
              f"F_uc {r['critical_unlock_force_N'] / 1e3:6.3f} kN{extra}")

    print(f"Lock-spring optimization: min F_uc s.t. theta_ov0 = {result['target_initial_overcentre_angle_deg']:.2f} "
          f"+/- {result['constraint_tolerance_deg']} deg")
    line("default", result["default"])
    line("optimum (SLSQP)", result["optimum"], f"  ({result['reduction_percent']:+.1f} %)")
    ga = result["baseline_ga"]
    line("GA baseline", ga if ga.get("critical_unlock_force_N") is not None else None,
         f"  ({ga['critical_unlock_force_at_target_N'] / 1e3:.3f} kN at the target)"
         if ga.get("critical_unlock_force_at_target_N") is not None else "")
    if result.get("scan") and result["scan"].get("best"):
        line("scan best", result["scan"]["best"])
    line("paper default", result["paper"]["default"])
    line("paper optimum", result["paper"]["optimum"], f"  ({result['paper']['reduction_percent']:+.0f} %)")
    print(f"  evaluations: SLSQP {result['model_evaluations']} in {result['wall_time_s']:.1f} s "
          f"(single start {result['gradient_single_start']['model_evaluations']}); "
          f"GA {ga['model_evaluations']} in {ga['wall_time_s']:.1f} s")
    s = result["sensitivity"]["s_l"]
    print(f"  at the optimum: +/-1 mm of s_l moves F_uc by {s['force_change_for_tolerance_N']:.1f} N and "
          f"theta_ov0 by {s['angle_change_for_tolerance_deg']:.2f} deg")
    if result["tradeoff"]:
        a = result["tradeoff"]
        print(f"  trade-off: F_uc* from {a[0]['critical_unlock_force_N'] / 1e3:.3f} kN at "
              f"{a[0]['initial_overcentre_angle_deg']:.1f} deg to {a[-1]['critical_unlock_force_N'] / 1e3:.3f} kN at "
              f"{a[-1]['initial_overcentre_angle_deg']:.1f} deg")


def markdown_report(result: dict) -> str:
    """The tables of docs/optimization.md from a ``run_optimize`` result (its generated section)."""
    def r(name, d, extra=""):
        if d is None or d.get("critical_unlock_force_N") is None:
            return f"| {name} | — | — | — | — | — | {extra} |"
        return (f"| {name} | {d['k_N_per_m'] / 1e3:.3f} | {d['free_length_m']:.4f} | {d['s_l_m']:.4f} | "
                f"{d['initial_overcentre_angle_deg']:.2f} | {d['critical_unlock_force_N'] / 1e3:.3f} | {extra} |")

    ga, sc, kk = result["baseline_ga"], result["scan"], result["kkt"]
    red = result["reduction_percent"]
    lines = [
        f"Generated from a run of `run_optimize` ({'quick' if result['quick'] else 'full'}; total "
        f"{result['total_wall_time_s']:.0f} s on this machine). Target theta_ov0 = "
        f"{result['target_initial_overcentre_angle_deg']:.2f} deg (the default design's, in this model), "
        f"tolerance {result['constraint_tolerance_deg']} deg.",
        "",
        "| design | k (kN/m) | l_u (m) | s_l (m) | theta_ov0 (deg) | F_uc (kN) | notes |",
        "|---|---|---|---|---|---|---|",
        r("default (model)", result["default"]),
        r("our optimum (SLSQP)", result["optimum"],
          f"{red:+.1f} %; {result['model_evaluations']} model evaluations in {result['wall_time_s']:.1f} s "
          f"({result['starts_succeeded']}/{len(result['starts'])} starts agree within "
          f"{result['starts_spread_percent']:.1e} %; one start: {result['gradient_single_start']['model_evaluations']}, "
          f"{result['gradient_single_start']['wall_time_s']:.1f} s)"),
        r("GA baseline (differential evolution)", ga,
          (f"{ga['critical_unlock_force_at_target_N'] / 1e3:.3f} kN moved to the target; "
           if ga.get("critical_unlock_force_at_target_N") is not None else "")
          + f"{ga['model_evaluations']} model evaluations ({ga['evaluations']['cusp_solves']} cusp solves) in "
          f"{ga['wall_time_s']:.1f} s, {ga['generations']} generations x {ga['population']}"),
        r("brute-force scan best", sc.get("best"),
          f"{sc['grid'][0]} x {sc['grid'][1]} grid in (l_u, s_l), k from the constraint, {sc['feasible_nodes']} "
          f"nodes feasible; optimum {sc['optimum_vs_scan_percent']:+.2f} % vs scan"),
        r("paper default (Table 3)", result["paper"]["default"]),
        r("paper optimum (Table 3)", result["paper"]["optimum"], f"{result['paper']['reduction_percent']:+.0f} %"),
        r("paper optimum in this model", result.get("paper_optimum_in_model"), "the paper's (k, l_u, s_l) as given"),
        r("paper (l_u, s_l), k from our constraint", result.get("paper_lu_sl_with_k_from_constraint"),
          "k outside the bounds" if result.get("paper_lu_sl_with_k_from_constraint") and
          result["paper_lu_sl_with_k_from_constraint"]["k_N_per_m"] > result["bounds"]["k_N_per_m"][1] else ""),
        "",
        f"KKT at our optimum: active bounds lower {kk['active_lower']}, upper {kk['active_upper']}; "
        f"multiplier of the constraint dF_uc*/dtheta_ov0 = {result['lagrange_multiplier_N_per_deg']:.1f} N/deg; "
        "what moving an active bound would buy (reduced gradient): "
        + ", ".join(f"{n} {kk['reduced_gradient_per_unit'][n]:.4g} N per {u}"
                    for n, u in zip(VARIABLES, ("N/m", "m", "m")) if n in kk["active_lower"] + kk["active_upper"])
        + ".",
        "",
        "Sensitivity at our optimum (k, l_u, s_l held otherwise):",
        "",
        "| variable | dF_uc/dX | dtheta_ov0/dX | tolerance | F_uc change | theta_ov0 change |",
        "|---|---|---|---|---|---|",
    ]
    units = dict(k=("N per N/m", "deg per N/m", "N/m"), l_u=("N/m", "deg/m", "m"), s_l=("N/m", "deg/m", "m"))
    for n in VARIABLES:
        s = result["sensitivity"][n]
        dF = next(v for k_, v in s.items() if k_.startswith("dF_uc"))
        dT = next(v for k_, v in s.items() if k_.startswith("dtheta"))
        tol = s["tolerance"]
        tol_s = f"+/-{tol * 1e3:g} mm" if n != "k" else f"+/-{tol:g} N/m"
        lines.append(f"| {n} | {dF:.4g} {units[n][0]} | {dT:.4g} {units[n][1]} | {tol_s} | "
                     f"+/-{s['force_change_for_tolerance_N']:.1f} N | +/-{s['angle_change_for_tolerance_deg']:.3f} deg |")
    lines += ["", "Trade-off (optimal F_uc for each lock angle, warm-started along the curve):", "",
              "| theta_ov0 (deg) | F_uc* (kN) | k (kN/m) | l_u (m) | s_l (m) |", "|---|---|---|---|---|"]
    for t in result["tradeoff"]:
        lines.append(f"| {t['initial_overcentre_angle_deg']:.1f} | {t['critical_unlock_force_N'] / 1e3:.3f} | "
                     f"{t['k_N_per_m'] / 1e3:.3f} | {t['free_length_m']:.4f} | {t['s_l_m']:.4f} |")
    if result.get("tradeoff_infeasible_deg"):
        lines.append(f"\nNo feasible optimum inside the bounds at {result['tradeoff_infeasible_deg']} deg.")
    return "\n".join(lines) + "\n"


def update_doc(result: dict, doc: str) -> None:
    """Refresh the generated section (between <!-- BEGIN generated --> and <!-- END generated -->) of a doc."""
    begin, end = "<!-- BEGIN generated -->", "<!-- END generated -->"
    text = open(doc).read() if os.path.exists(doc) else "# Optimization\n"
    block = f"{begin}\n{markdown_report(result).rstrip()}\n{end}"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    write_text(doc, text)


def main(argv=None) -> dict:
    """``python -m mlg_pin.optimization --out DIR [--urdf PATH] [--quick] [--doc docs/optimization.md]``"""
    import argparse
    ap = argparse.ArgumentParser(prog="python -m mlg_pin.optimization", description=main.__doc__)
    ap.add_argument("--out", required=True)
    ap.add_argument("--urdf", default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--doc", default=None, help="refresh this doc's generated section from the run")
    a = ap.parse_args(argv)
    result = run_optimize(a.out, urdf=a.urdf, progress=not a.no_progress, quick=a.quick)
    print_optimization(result)
    if a.doc:
        update_doc(result, a.doc)
    return result


if __name__ == "__main__":
    main()
