"""One gear per sample: the critical unlock force and angle, theta_ov0 and the locked band.

``SampleEvaluator`` is built once per worker process from a job (the gear's URDF text, the sampled
parameters, the outputs wanted): it solves the nominal gear cold (lock, structural angle, cusp)
with the implicit-function derivatives of each in the sampled parameters, then solves each sample
as a nearby gear of the nominal (``analysis.nearby``): Newton from the nominal's first-order
prediction (a tolerance is small: one or two iterations), falling back to the previous sample's
solution and then to a cold solve.  Every returned number is
a converged solve of the sample's own gear (``model.at(p)``): a sample that does not converge, or
converges to another state (the other cusp, an unstable lock), is reported with its reason.

Chunks are plain arrays in and out (``evaluate_chunk``), so that a Dask worker on another machine
needs only the job: the URDF travels as text.
"""
from __future__ import annotations

import hashlib
import math

import numpy as np

import continuation as cont

from ..errors import ConvergenceError, GearError, one_line
from ..model import Gear, statics
from ..model.description import parse_description
from ..analysis.branches import lock as find_lock, structural_angle
from ..analysis.problems import equilibrium_problem
from ..analysis.nearby import SAME_STATE, Known, nearby_cusp, nearby_lock
from ..analysis.cusp import critical_unlock
from ..analysis.unlock import locked_region_edges
#: the columns of a chunk's result (SI); NaN where a sample failed or an output was not asked for
#: (the structural angle: NaN where a geometry sample only estimated it, its states far from it)
COLUMNS = ("critical_unlock_force", "critical_unlock_angle", "initial_overcentre_angle",
           "locked_band_below", "locked_band_above", "structural_angle")
#: the cusp Newton's tolerance on the scaled update for samples (the nominal uses 1e-10)
SAMPLE_TOL = 1e-9
#: a structural angle's bracket about the nominal's (deg) for a sample that moves the geometry
THETA_S_BRACKET = 3.0
#: the floor (rad) of the margin by which a geometry sample's lock and cusp must clear its
#: predicted structural angle to be classed on the prediction
#: (``SampleEvaluator._structural_angle_estimate``); nearer, theta_s is solved
ESTIMATE_MARGIN = 0.02


def make_job(model, names, outputs, p=None, label: str = "", same_state: float | None = SAME_STATE) -> dict:
    """What a worker needs to evaluate samples of ``model`` in ``names``: the URDF text (a .xacro
    travels expanded), the parameters at which the others stay (SI), the outputs.  ``same_state``:
    how far (rad) a sample's cusp and lock may lie from the nominal's (None: anywhere on their
    branches, for a map over wide ranges)."""
    roles = model.roles
    p = model.parameter_vector(base=p, **{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})
    d = model.root_description
    job = dict(xml=d.xml, path=label or str(d.path), names=list(names), outputs=list(outputs),
               p=[float(v) for v in p], same_state=same_state)
    job["id"] = hashlib.sha256(repr(sorted((k, str(v)) for k, v in job.items())).encode()).hexdigest()[:16]
    return job


class SampleEvaluator:
    """Samples of one job, solved warm (see the module docstring)."""

    def __init__(self, job: dict):
        self.job = job
        self.model = Gear(parse_description(job["xml"], job["path"]))
        m = self.model
        self.names = list(job["names"])
        self.idx = np.array([m.param_index(n) for n in self.names], int)
        self.geometric = any(n in m.geometric_parameters for n in self.names)
        self.want_band = "locked_band" in job["outputs"]
        self.p0 = np.array(job["p"], float)
        same = job.get("same_state", SAME_STATE)
        self.same_state = math.inf if same is None else float(same)
        roles = m.roles
        self.M, self.F = roles.retraction_moment.name, roles.unlock_force.name
        self.iM, self.iF = m.param_index(self.M), m.param_index(self.F)
        # the nominal, cold, with its derivatives in the sampled parameters
        md = m.differentiating(self.names)
        self.theta_s0 = structural_angle(m)
        if self.geometric and not self.want_band:
            self._init_structural_angle(m)
        self.lock0, _ = find_lock(m, self.p0, self.theta_s0)
        self.lock_dx = statics.parameter_tangent(md, self.lock0, self.p0, self.names)
        self.theta0 = m.overcentre_angle(self.lock0)
        cu = critical_unlock(md, self.p0, theta_s=self.theta_s0)
        prob = equilibrium_problem(md, cu.x, cu.p)
        cp = cont.locate_cusp(prob, cu.x, cu.p, params=(self.M, self.F), tol=1e-10)
        if not cp.converged:
            raise ConvergenceError(f"the nominal cusp does not converge ({cp.message})")
        self.cusp0 = cp
        self.cusp_x0, self.cusp_p0 = cp.x.copy(), prob.p_vector(cp.p)
        self.cusp_dx = np.column_stack([cp.dx(n) for n in self.names])
        self.cusp_dM = np.array([cp.sensitivity(n)[self.M] for n in self.names])
        self.cusp_dF = np.array([cp.sensitivity(n)[self.F] for n in self.names])
        self.cusp_angle0 = m.overcentre_angle(cp.x)
        self.v0, self.w0 = cp.v, cp.w
        self.known_lock = Known(self.lock0, self.theta0, self.p0, self.lock_dx, self.idx)
        # a tolerance is small: a sample's cusp is one or two Newton steps from the prediction
        self._warm_cusp = dict(tol=SAMPLE_TOL, max_iter=12, null_vectors=(self.v0, self.w0), sensitivities=False)
        self._prev = None             # the last good sample: (dv, lock x, cusp x, cusp p)

    # ------------------------------------------------------------------ one sample
    def evaluate(self, values) -> tuple[np.ndarray, str]:
        """(row of COLUMNS, "" or why it failed) for the sampled parameters at ``values`` (SI)."""
        out = np.full(len(COLUMNS), np.nan)
        p = self.p0.copy()
        p[self.idx] = values
        dv = np.asarray(values, float) - self.p0[self.idx]
        try:
            m = self.model.at(p)
            theta_s, margin = self.theta_s0, 0.0
            if self.geometric:
                theta_s, margin = self._structural_angle_estimate(m, dv)
        except (GearError, np.linalg.LinAlgError) as exc:
            return out, one_line(exc)
        lock, cusp = self._lock_and_cusp(m, p, dv, theta_s)
        if margin and not (lock.success and cusp.success and lock.start == cusp.start == "prediction"
                           and lock.angle < -theta_s - margin and cusp.angle > theta_s + margin):
            # a state near theta_s, or one the estimate may have classed otherwise: the
            # sample's own theta_s, and the solves again on it
            try:
                theta_s, margin = self._structural_angle(m, dv), 0.0
            except (GearError, np.linalg.LinAlgError) as exc:
                return out, one_line(exc)
            lock, cusp = self._lock_and_cusp(m, p, dv, theta_s)
        if not lock.success:
            return out, lock.message
        if not cusp.success:
            return out, cusp.message
        x_lock, x_cusp, p_cusp = lock.x, cusp.x, cusp.p
        out[0] = p_cusp[self.iF]
        out[1] = m.overcentre_angle(x_cusp)
        out[2] = m.overcentre_angle(x_lock)
        if not margin:
            out[5] = theta_s
        if self.want_band:
            try:
                e = locked_region_edges(m, p, theta_s=theta_s)
                out[3], out[4] = e["below"], e["above"]
            except GearError as exc:
                return out, "locked band: " + one_line(exc)
        self._prev = (dv, x_lock, x_cusp, p_cusp)
        return out, ""

    def _lock_and_cusp(self, m, p, dv, theta_s):
        """The sample's lock and cusp (``NearbySolve``s), warm (the cusp only if the lock is solved)."""
        prev = self._prev
        lock = nearby_lock(m, p, theta_s, self.known_lock, None if prev is None else prev[1], self.same_state)
        if not lock.success:
            return lock, lock
        cusp = nearby_cusp(m, p, theta_s, self._cusp_starts(p, dv), self.cusp_angle0, self.same_state,
                           anchored=True, warm_options=self._warm_cusp)
        return lock, cusp

    def _structural_angle_estimate(self, m, dv) -> tuple[float, float]:
        """(theta_s, margin): the sample's straight side-stay to within ``margin`` (rad), enough
        to class its lock (below -theta_s) and cusp (above theta_s) when they lie farther from
        it (a tolerance sample's: 30 to 50 deg away): the nominal's first-order prediction, no
        assembly, its error bounded by ten times its first-order move plus ESTIMATE_MARGIN (the
        error is second order: at most 3.5e-4 rad for moves up to 1.4e-2 rad, 60 samples of
        benchmarks/tolerance.py's geometry laws).  Margin 0: theta_s solved
        (``_structural_angle``), as the locked band's edges start from it."""
        if self.want_band:
            return self._structural_angle(m, dv), 0.0
        move = float(self.theta_s_grad @ dv)
        return self.theta_s0 + move, 10.0 * abs(move) + ESTIMATE_MARGIN

    def _init_structural_angle(self, m) -> None:
        """For samples that move the geometry: the nominal's straight side-stay theta_s0 as the
        root of S(theta_ov, p) = dtheta1/dtheta_ov, its rate dS/dtheta_ov, and its first-order
        change with the sampled parameters, -(dS/dp) / (dS/dtheta_ov) (central differences)."""
        def slope(t, p):
            return statics.retraction_slope(m.at(p), m.at(p).assemble(theta_ov=t, seed=self.q_s0))

        self.q_s0 = m.assemble(theta_ov=self.theta_s0)
        h = 1e-4
        self.slope_rate0 = (slope(self.theta_s0 + h, self.p0) - slope(self.theta_s0 - h, self.p0)) / (2 * h)
        grad = np.zeros(len(self.names))
        for k, i in enumerate(self.idx):
            step = 1e-6 * max(1.0, abs(self.p0[i]))
            pp, pm = self.p0.copy(), self.p0.copy()
            pp[i] += step
            pm[i] -= step
            grad[k] = -(slope(self.theta_s0, pp) - slope(self.theta_s0, pm)) / (2 * step) / self.slope_rate0
        self.theta_s_grad = grad

    def _structural_angle(self, m, dv) -> float:
        """The sample's straight side-stay (``structural_angle``: the root of dtheta1/dtheta_ov,
        rising): secant steps from the nominal's first-order prediction, the first along the
        nominal's slope rate, each assembly seeded by the last (three or four assemblies); the
        bracketed walk about the nominal's if they do not settle there, or at once if the locked
        band is asked for: its edges start from +-theta_s, and the walk's brentq and these steps
        agree only to ~1e-12 rad (the slopes' rounding), which the edges would carry."""
        if self.want_band:
            return self._structural_angle_walk(m)
        t, q, rate = self.theta_s0 + self.theta_s_grad @ dv, self.q_s0, self.slope_rate0
        window = math.radians(THETA_S_BRACKET)
        prev = None
        jx = np.zeros((m.nx, m.nx))            # dF/dx's closure rows, all configuration_tangent reads
        grad1 = m.retraction_gradient()
        for _ in range(10):
            try:
                # (the closures' Jacobian from the assembly's own last evaluation: a full
                # residual + Jacobian fewer per step)
                q, jx[m.geometry_rows, : m.nq] = m.assemble_with_jacobian(t, seed=q)
            except GearError:
                break
            dq = statics.configuration_tangent(m, q, jac=(jx, None))
            s = float(grad1 @ dq)                  # (statics.retraction_slope's product)
            if prev is not None and abs(t - prev[0]) > 1e-9:     # (closer: the slopes' rounding)
                rate = (s - prev[1]) / (t - prev[0])
            if not rate > 0.0:                     # not rising here: leave it to the walk
                break
            step = -s / rate
            prev = (t, s)
            t += step
            q = q + dq * step                      # the next assembly's seed: its first order
            if abs(t - self.theta_s0) > window:
                break
            if abs(step) <= 4e-12:                # (the slopes' rounding: steps of ~1.5e-12 rad)
                return t
        return self._structural_angle_walk(m)

    def _structural_angle_walk(self, m) -> float:
        """``structural_angle`` bracketed within THETA_S_BRACKET of the nominal's, else anywhere."""
        deg = math.degrees(self.theta_s0)
        try:
            return structural_angle(m, bracket_deg=(max(0.3, deg - THETA_S_BRACKET), deg + THETA_S_BRACKET))
        except GearError:
            return structural_angle(m)

    def _cusp_starts(self, p, dv) -> list:
        """The cusp's warm starts: the nominal's first-order prediction (state, moment and force
        along the cusp system's tangent), then the previous sample's cusp."""
        gp = p.copy()
        gp[self.iM] = self.cusp_p0[self.iM] + self.cusp_dM @ dv
        gp[self.iF] = self.cusp_p0[self.iF] + self.cusp_dF @ dv
        starts = [("prediction", (self.cusp_x0 + self.cusp_dx @ dv, gp))]
        if self._prev is not None:
            gq = p.copy()
            gq[[self.iM, self.iF]] = self._prev[3][[self.iM, self.iF]]
            starts.append(("previous", (self._prev[2], gq)))
        return starts


# ------------------------------------------------------------------------ chunks (worker side)
_EVALUATORS: dict[str, SampleEvaluator] = {}


def evaluator_for(job: dict) -> SampleEvaluator:
    """This process's evaluator of ``job`` (built once: the nominal solve is the costly part)."""
    ev = _EVALUATORS.get(job["id"])
    if ev is None:
        _EVALUATORS.clear()                       # one study at a time per worker
        ev = _EVALUATORS[job["id"]] = SampleEvaluator(job)
    return ev


def evaluate_chunk(job: dict, values: np.ndarray) -> dict:
    """Every row of ``values`` (samples x names, SI): ``{"values": rows of COLUMNS, "failures":
    [(row, reason), ...]}``.  Runs in a worker; pure in its inputs (the same rows give the same
    numbers wherever they run)."""
    ev = evaluator_for(job)
    ev._prev = None                               # a chunk's numbers do not depend on the worker's history
    values = np.asarray(values, float)
    res = np.full((values.shape[0], len(COLUMNS)), np.nan)
    failures = []
    for i, row in enumerate(values):
        res[i], why = ev.evaluate(row)
        if why:
            failures.append((i, why))
    return {"values": res, "failures": failures}
