"""Pseudo-arclength continuation: settings, stepping and step-size control.

One step: tangent predictor ``z + ds t``, bordered Newton corrector, acceptance
checks (corrector converged, stayed within ``max_corrector_dist * ds`` of the
predictor, tangent turned by less than ``max_angle_deg``), then special-point
detection on the accepted interval, stopping tests and step adaptation.

Arclength uses a weighted norm on scaled unknowns ``(x / x_scale, p / p_scale)``:
``|dz|^2 = (1 - theta)/n * sum(dx_hat^2) + theta * dp_hat^2`` (BifurcationKit's
``theta``), so a moment of 1e5 N.m and an angle of 1 rad can share one step.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import LinAlgWarning

from .branch import Branch, SpecialPoint
from .errors import ConvergenceError, InputError
from .newton import BorderedCorrector, finite, lu_sign_logdet, newton_fixed
from .problem import fmt
from .special_points import cos_angle, detect_and_locate, illinois
from .status import StopStatus

__all__ = ["ContinuationSettings", "continuation"]


@dataclass
class ContinuationSettings:
    """Options of `continuation` (and `fold_continuation`).

    Step sizes are in the weighted scaled arclength described in the module
    docstring.  ``direction`` is the initial sign of the parameter component of
    the tangent.  ``bounds`` / ``observable_bounds`` map names to ``(lo, hi)``:
    the branch stops exactly on the bound.  ``stop_at`` is a tuple of labels
    after whose first (located) occurrence the branch stops, e.g. ``("LP",)``.
    """

    ds: float = 1e-2
    ds_min: float = 1e-8
    ds_max: float = 1e-1
    max_steps: int = 1000
    newton_tol: float = 1e-10          # on max|F|
    newton_step_tol: float = 1e-12     # on max|scaled Newton update|
    newton_max_iter: int = 10
    direction: int = +1
    bounds: dict = field(default_factory=dict)
    observable_bounds: dict = field(default_factory=dict)
    detect_folds: bool = True
    detect_branch_points: bool = True
    detect_stability_changes: bool = True
    detect_events: bool = True
    locate_special_points: bool = True
    stop_at_closed_loop: bool = True
    stop_at: tuple = ()
    theta: float = 0.5
    max_angle_deg: float = 30.0
    max_corrector_dist: float = 0.5
    step_grow: float = 1.5
    step_shrink: float = 0.5
    n_iter_grow: int = 3               # grow ds if Newton needed <= this many iterations
    n_iter_shrink: int = 6             # shrink ds if it needed >= this many
    locate_tol: float = 1e-10          # arclength tolerance of secant searches
    fold_tol: float = 1e-10            # scaled Newton-step tolerance of fold location
    fold_max_iter: int = 25
    verbose: bool = False

    def validate(self):
        if not (0 < self.ds_min <= self.ds_max) or not (self.ds > 0):
            raise InputError("need 0 < ds_min <= ds_max and ds > 0")
        if self.direction not in (1, -1):
            raise InputError("direction must be +1 or -1")
        if not (0 < self.theta < 1):
            raise InputError("theta must be in (0, 1)")
        if self.max_steps < 1 or self.newton_max_iter < 1:
            raise InputError("max_steps and newton_max_iter must be >= 1")


class _Pt:
    """State at an accepted point (kept minimal: the loop creates one per step)."""

    __slots__ = ("z", "t", "sg", "ld", "stab", "ev", "s")

    def __init__(self, z, t, sg, ld, stab, ev, s):
        self.z, self.t, self.sg, self.ld, self.stab, self.ev, self.s = z, t, sg, ld, stab, ev, s


class _Stepper:
    """Runs one continuation; also the context used by special-point location."""

    def __init__(self, prob, param, opts, x0, p0):
        opts.validate()
        self.prob, self.opts, self.param = prob, opts, str(param)
        self.k = prob.param_index(self.param)
        self.n = n = prob.n
        self.p_work = prob.p_vector(p0) if not isinstance(p0, np.ndarray) else p0.astype(float).copy()
        x = prob.x0.copy() if x0 is None else np.asarray(x0, dtype=float).copy()
        if x.shape != (n,):
            raise InputError(f"x0 must have shape ({n},), got {x.shape}")
        for name in opts.bounds:
            prob.param_index(name)
        for name in opts.observable_bounds:
            if name not in prob.observables:
                raise InputError(f"unknown observable {name!r} in observable_bounds; known: {list(prob.observables)}")
        self.detect_folds = opts.detect_folds
        self.S = np.concatenate([prob.x_scale, [prob.p_scale[self.k]]])
        self.omega = np.concatenate([np.full(n, (1.0 - opts.theta) / n), [opts.theta]])
        self.W = self.omega / self.S**2
        self.corr = BorderedCorrector(prob, self.k, self.omega, self.S, opts.newton_tol,
                                      opts.newton_max_iter, opts.newton_step_tol, opts.max_corrector_dist)
        self.tests = []
        if opts.detect_events:
            self.tests += [("UZ", name, g) for name, g in prob.events.items()]
        self.tests += list(getattr(prob, "special_tests", []))
        self.x_init = x

    # ------------------------------------------------------------ utilities
    def wnorm(self, dz):
        return math.sqrt(float(self.W @ (dz * dz)))

    def _p(self, z):
        self.p_work[self.k] = z[self.n]
        return self.p_work

    def point_at(self, sigma, a):
        """Corrected point at arclength sigma from a along a's tangent (None if failed)."""
        z, ok = self.corr.correct(a.z + sigma * a.t, a.z, a.t, sigma, self.p_work)
        return z if ok else None

    def tangent_at(self, z, a):
        """Tangent at z oriented like a's; a's tangent where undefined (exactly at a BP)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LinAlgWarning)
            t, _ = self.corr.tangent(z[: self.n], self._p(z), a.t, reuse=False)
        if t is None or not np.all(np.isfinite(t)):
            return a.t.copy()
        return t

    def det_at(self, z, a):
        with warnings.catch_warnings():
            # Exactly at a branch point the bordered matrix is singular: det = 0 is the answer.
            warnings.simplefilter("ignore", LinAlgWarning)
            ok = self.corr.assemble(z[: self.n], self._p(z), a.t)
        if not ok:
            return None
        sg, ld = lu_sign_logdet(self.corr.lu)
        # Scaled by a's |det| so the secant works on O(1) numbers (no overflow).
        return sg * math.exp(min(ld - a.ld, 700.0))

    def eval_stability(self, z):
        return self.prob.stability(z[: self.n], self._p(z))

    def eval_fn(self, g, z):
        return float(g(z[: self.n], self._p(z)))

    def make_special(self, label, z, t, located, name="", residual_norm=None):
        x = z[: self.n].copy()
        p = self._p(z)
        if residual_norm is None:
            residual_norm = float(np.max(np.abs(self.prob.residual(x, p))))
        return SpecialPoint(label=label, index=-1, x=x, p=self.prob.p_dict(p), param=self.param,
                            observables=self.prob.observe(x, p), tangent=None if t is None else t.copy(),
                            located=located, residual_norm=residual_norm,
                            stability=self.prob.stability(x, p), name=name)

    def _state(self, z, t, sg, ld, s):
        x, p = z[: self.n], self._p(z)
        ev = np.array([float(g(x, p)) for (_, _, g) in self.tests]) if self.tests else None
        return _Pt(z, t, sg, ld, self.prob.stability(x, p), ev, s)

    # ------------------------------------------------------------ recording
    def _record(self, z, t, s, stab=False):
        x, p = z[: self.n], self._p(z)
        self.X.append(x.copy())
        self.PK.append(z[self.n])
        self.T.append(t.copy())
        self.SA.append(s)
        # stability may be an eigenvalue solve: reuse the value already computed for this point
        self.STAB.append(self.prob.stability(x, p) if stab is False else stab)
        for name, val in self.prob.observe(x, p).items():
            self.OBS[name].append(val)
        hook = getattr(self.prob, "accept_point", None)
        if hook is not None:
            hook(x, p)

    def _add_special(self, sp, z, t, s):
        sp.index = len(self.X)
        self._record(z, t, s, sp.stability)
        self.specials.append(sp)

    # ------------------------------------------------------------ main loop
    def run(self) -> Branch:
        prob, opts, n, k = self.prob, self.opts, self.n, self.k
        c0 = prob.counts()
        p = self.p_work
        x, ok, _, rn, msg = newton_fixed(prob, self.x_init, p, opts.newton_tol, 4 * opts.newton_max_iter,
                                         opts.newton_step_tol)
        if not ok:
            raise ConvergenceError(f"initial point did not converge at {self.param} = {fmt(p[k])}: {msg}")
        z = np.concatenate([x, [p[k]]])
        # Initial tangent: null vector of the scaled [F_x, F_p] (SVD copes with a start at a fold).
        J = prob.jac_x(x, p)
        Jp = prob.jac_p_col(x, p, k)
        M = np.column_stack([J * self.S[:n], Jp * self.S[n]])
        th = np.linalg.svd(M)[2][-1]
        t = self.S * th
        t /= self.wnorm(t)
        if t[n] * opts.direction < 0 or (t[n] == 0 and opts.direction < 0):
            t = -t
        t, (sg, ld) = self.corr.tangent(x, p, t, reuse=False)
        if t is None or not np.all(np.isfinite(t)):
            raise ConvergenceError("could not compute the initial tangent (non-finite Jacobian)")
        self.X, self.PK, self.T, self.SA, self.STAB = [], [], [], [], []
        self.OBS = {name: [] for name in prob.observables}
        self.specials = []
        a = self._state(z, t, sg, ld, 0.0)
        ep0 = self.make_special("EP", z, t, True, name="start")
        self._add_special(ep0, z, t, 0.0)
        z0, t0 = z.copy(), t.copy()
        max_dist0 = 0.0
        ds = min(opts.ds, opts.ds_max)
        cos_max = math.cos(math.radians(opts.max_angle_deg))
        steps = failed = 0
        success, stop, status = True, None, None
        lo_hi = {name: (prob.param_index(name), lo, hi) for name, (lo, hi) in opts.bounds.items()}
        out = self._outward_from_bound(z, t)
        if out is not None:
            stop, status = out, StopStatus.STARTED_OUT_OF_BOUNDS
        while stop is None:
            if steps >= opts.max_steps:
                stop = f"reached max_steps = {opts.max_steps} at {self.param} = {fmt(a.z[n])}"
                status = StopStatus.MAX_STEPS
                break
            zb, ok = self.corr.correct(a.z + ds * a.t, a.z, a.t, ds, p)
            why = self.corr.message
            if ok:
                iters = self.corr.iterations
                tb, (sgb, ldb) = self.corr.tangent(zb[:n], self._p(zb), a.t)
                if tb is None or not finite(tb):
                    ok, why = False, "non-finite tangent"
                elif cos_angle(self.W, a.t, tb) < cos_max:
                    ok, why = False, f"tangent turned by more than {opts.max_angle_deg:g} deg"
            if not ok:
                failed += 1
                ds *= opts.step_shrink
                if opts.verbose:
                    print(f"  step rejected ({why}); ds -> {ds:.3g}")
                if ds < opts.ds_min:
                    success, status = False, StopStatus.CORRECTOR_FAILED
                    stop = (f"corrector failed to converge ({why}) at ds = {ds:.3g} < ds_min = "
                            f"{opts.ds_min:.3g} near {self.param} = {fmt(a.z[n])}")
                continue
            steps += 1
            # -------- bounds: land exactly on the first bound crossed in this step
            crossing = self._first_crossing(a, zb, ds, lo_hi)
            if crossing is not None:
                sig, zc, what = crossing
                tc = self.tangent_at(zc, a)
                if tc is not None:
                    ds_eff, zb, stop, status = sig, zc, what, StopStatus.BOUND
                    tb, (sgb, ldb) = tc, lu_sign_logdet(self.corr.lu)
                else:
                    ds_eff = ds
            else:
                ds_eff = ds
            b = self._state(zb, tb, sgb, ldb, a.s + ds_eff)
            # -------- special points inside (a, b)
            found = detect_and_locate(self, a, b, ds_eff)
            if (opts.locate_special_points and ds_eff > 16 * opts.ds_min and stop is None
                    and any(sp.label in ("LP", "BP") and not sp.located for _, sp, _, _ in found)):
                # A fold/branch-point test changed sign but no such point lies on
                # the step: the usual signature of a jump to another branch (e.g.
                # across the two sheets of a thin hyperbola).  Retry shorter.
                steps -= 1
                failed += 1
                ds *= opts.step_shrink
                if opts.verbose:
                    print(f"  step rejected (unlocatable {[sp.label for _, sp, _, _ in found]}); ds -> {ds:.3g}")
                continue
            for sigma, sp, zs, ts in found:
                self._add_special(sp, zs, ts if ts is not None else a.t, a.s + sigma)
                if opts.verbose:
                    print(f"  {sp!r}")
                if sp.label in opts.stop_at and stop is None:
                    stop = f"reached the first {sp.label} at {self.param} = {fmt(sp.p[self.param])}"
                    status = StopStatus.SPECIAL_POINT
            self._record(zb, tb, b.s, b.stab)
            if opts.verbose:
                print(f"step {steps}: {self.param} = {fmt(zb[n])}, ds = {ds:.3g}, newton iters = {iters}")
            # -------- closed loop: the chord a->b passes by the start point
            if opts.stop_at_closed_loop and stop is None:
                chord = zb - a.z
                d0 = z0 - a.z
                cc = float(self.W @ (chord * chord))
                lam = float(self.W @ (chord * d0)) / cc if cc > 0 else -1.0
                max_dist0 = max(max_dist0, self.wnorm(zb - z0))
                if (max_dist0 > 3.0 * math.sqrt(cc) and 0.0 <= lam <= 1.0
                        and self.wnorm(d0 - lam * chord) <= 0.25 * math.sqrt(cc)
                        and float(self.W @ (tb * t0)) > 0):
                    stop = f"closed loop: returned to the start point after arclength {b.s:.6g}"
                    status = StopStatus.CLOSED_LOOP
            # -------- step-size control
            if iters <= opts.n_iter_grow:
                ds = min(ds * opts.step_grow, opts.ds_max)
            elif iters >= opts.n_iter_shrink:
                ds = max(ds * opts.step_shrink, opts.ds_min)
            a = b
        ep1 = self.make_special("EP", a.z, a.t, True, name="end")
        ep1.index = len(self.X) - 1
        ep1.message = stop
        self.specials.append(ep1)
        c1 = prob.counts()
        N = len(self.X)
        P = np.tile(self.p_work, (N, 1))
        P[:, k] = self.PK
        stab = None if prob.stability_fn is None else np.array(self.STAB, dtype=float)
        return Branch(param=self.param, param_names=list(prob.param_names), x=np.array(self.X),
                      p=P, arclength=np.array(self.SA), tangent=np.array(self.T),
                      observables={nm: np.array(v) for nm, v in self.OBS.items()}, stability=stab,
                      special_points=self.specials, stop_reason=stop, success=success,
                      n_residual_evals=c1[0] - c0[0], n_jacobian_evals=c1[1] - c0[1],
                      n_steps=steps, n_failed_steps=failed, params=(self.param,), status=status)

    def _outward_from_bound(self, z, t):
        """A start on (or outside) a bound whose tangent points out of the box stops at once: the
        crossing tests below see only sign changes, which a start on the bound never makes."""
        n = self.n
        checks = []
        for name, (lo, hi) in self.opts.bounds.items():
            if self.prob.param_index(name) == self.k:
                checks.append((name, lo, hi, z[n], t[n]))
        h = 1e-7
        for name, (lo, hi) in self.opts.observable_bounds.items():
            f = self.prob.observables[name]
            v0 = float(f(z[:n], self._p(z)))
            zh = z + h * t
            checks.append((name, lo, hi, v0, (float(f(zh[:n], self._p(zh))) - v0) / h))
        for name, lo, hi, v, slope in checks:
            tol = 1e-12 * max(1.0, abs(v))
            if lo is not None and (v < lo - tol or (v <= lo + tol and slope < 0)):
                return f"started on or below the lower bound {name} = {fmt(lo)}, moving out of it"
            if hi is not None and (v > hi + tol or (v >= hi - tol and slope > 0)):
                return f"started on or above the upper bound {name} = {fmt(hi)}, moving out of it"
        return None

    def _first_crossing(self, a, zb, ds, lo_hi):
        """First parameter/observable bound crossed between a and zb, located on the branch."""
        n = self.n
        cands = []
        for name, (i, lo, hi) in lo_hi.items():
            if i == self.k:
                va, vb = a.z[n], zb[n]
                fn = (lambda z: z[n])
            else:
                continue  # other parameters are fixed along the branch
            for bound, side in ((lo, "lower"), (hi, "upper")):
                if bound is not None and (va - bound) * (vb - bound) < 0 or (bound is not None and vb == bound):
                    cands.append((name, bound, side, fn))
        for name, (lo, hi) in self.opts.observable_bounds.items():
            f = self.prob.observables[name]
            fn = (lambda z, f=f: float(f(z[:n], self._p(z))))
            va, vb = fn(a.z), fn(zb)
            for bound, side in ((lo, "lower"), (hi, "upper")):
                if bound is not None and ((va - bound) * (vb - bound) < 0 or vb == bound):
                    cands.append((name, bound, side, fn))
        best = None
        for name, bound, side, fn in cands:
            fa, fb = fn(a.z) - bound, fn(zb) - bound
            if fb == 0.0:
                sig, ok = ds, True
            else:
                sig, ok = illinois(lambda s: (lambda z: None if z is None else fn(z) - bound)(self.point_at(s, a)),
                                   0.0, ds, fa, fb, self.opts.locate_tol)
            if best is None or sig < best[0]:
                best = (sig, name, bound, side)
        if best is None:
            return None
        sig, name, bound, side = best
        zc = self.point_at(sig, a) if sig != ds else zb
        if zc is None:
            return None
        return sig, zc, f"reached {name} = {fmt(bound)} ({side} bound)"


def continuation(prob, param: str, opts: ContinuationSettings | None = None, x0=None, p0=None) -> Branch:
    """Follow the solution branch of ``prob`` in parameter ``param``.

    ``x0`` / ``p0`` (dict of overrides) replace the problem's starting point.
    The start is first corrected by Newton at fixed parameters (a
    `ConvergenceError` is raised if that fails).  Returns a `Branch`.
    """
    opts = ContinuationSettings() if opts is None else opts
    return _Stepper(prob, param, opts, x0, p0).run()
