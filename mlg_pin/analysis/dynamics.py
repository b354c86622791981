"""Forward dynamics of the closed-loop gear, reduced to its one degree of freedom.

Approach and why
----------------
The gear is a 1-DOF mechanism: its configurations form one curve, and theta_ov (the angle
between the lock links) is a global coordinate of that curve over the range that matters
(MODEL-NOTES, "The one degree of freedom"; theta1 is not: it is flat over the locked band).
Checked here: from below the stop (-10 deg) up to about +152 deg, where the curve turns in theta_ov
(|dq/dtheta_ov| grows past 18 and m(theta) past 5e5 kg*m^2 at theta1 ~ 65 deg; the loops do not
close at 154 deg).  The up-lock theta1 = 60 deg sits at theta_ov ~ 151 deg, close to that end:
simulations start no higher than theta1 ~ 40 deg (theta_ov ~ 143 deg) and stop at the up-lock.
The dynamics are therefore integrated *exactly on the constraint manifold* in the minimal
coordinate theta = theta_ov (Lagrange's equations of the second kind), not with Pinocchio's
``constraintDynamics`` on the tree:

- no constraint drift, no Baumgarte gains to tune, and no redundant closure row to regularise
  (PINOCCHIO-NOTES 5: the H loop is planar, one of its three rows is implied, and the proximal
  solver needs ``mu > 0`` to cope) -- the loops are closed by Newton at every evaluation
  (``tol`` 1e-12 m) and the state (theta, theta_dot) stays on the manifold by construction;
- two state variables instead of 2 x 6 + multipliers, so scipy's adaptive integrators take the
  steps the physics asks for; and the snap and stop events are one-line functions of theta;
- ``constraintDynamics`` is still used, as an independent check (``constrained_acceleration``
  and ``tests/test_dynamics.py``): both give the same theta_ddot.

Equations (SI: rad, N*m, kg*m^2, s).  With q(theta) the closed configuration,
z = dq/dtheta (``Gear.tangent_of_configuration``: Jc z = 0, dtheta_ov/dq . z = 1) and
q_dot = z theta_dot, q_ddot = z theta_ddot + w, where w = z' theta_dot^2 solves
``Jc w = -Jc_dot q_dot`` with ``dtheta_ov/dq . w = 0`` (the closure points' velocity-product
accelerations, from Pinocchio's ``forwardKinematics(q, v, 0)``), projecting Pinocchio's
equations of motion ``M q_ddot + nle = tau + Jc^T lam`` on z (z^T Jc^T = 0) gives::

    m(theta) theta_ddot = -z^T F_q(q, lam = 0; p)  -  z^T [rnea(q, q_dot, w) - g(q)]  -  (z^T C z) theta_dot

with m = z^T M z (``crba``), F_q(q, 0; p) = g + springs - actuators - moments = dV/dq the
gear's equilibrium residual with zero closure forces (so the first term is -dV/dtheta, the
potential and applied forces along the manifold), ``rnea(q, q_dot, w) - g`` the inertia terms
other than M z theta_ddot (Coriolis/centrifugal and the curvature of the manifold), and
C = diag(c_j) a light viscous damping at every tree joint (``damping``, N*m*s/rad; the default
2 N*m*s/rad gives a damping ratio of ~0.2 in the light locked band and < 1 % on the heavy
retracting part of the above branch, where the strut's 1300 kg dominate m).  With
C = 0 and fixed parameters, E = 1/2 m theta_dot^2 + V(q) (``Gear.potential_energy``) is
conserved: the tests check this as the truth test of the whole right-hand side.

Lock-link stop: a unilateral limit theta >= stop_angle (the URDF's ``stop_angle``), as an
inelastic contact: reaching it with theta_dot < 0 stops the links (theta_dot = 0); they stay
there while the free acceleration pushes into the stop and are released when it turns positive.

Inputs are parameter schedules (``LinearRamp``: slow ramps of M_act and F_u).  A *snap* is a fast
jump of theta_ov: |theta_dot| rises above ``snap_rate`` after a quiet (quasi-static) stretch; its
start is reported as the first time |theta_dot| crossed ``snap_rate`` (by a terminal event when
``stop_at_snap``, else interpolated between integrator steps), with the parameter values at that
time.  The default 0.05 rad/s is well above the quasi-static rate of the ramps used here
(<= 30 N*m/s) away from a fold and well below a snap's peak (about 1-50 rad/s).  As the ramp
slows, the snap start converges to the fold of the quasi-static branch (dynamic delay of a slow
passage through a saddle-node, ~ rate^(2/3)); ``examples/time_domain_crosscheck.py`` and
``benchmarks/time_domain.py`` show it.  Near a cusp the snap shrinks to nothing and a threshold
cannot separate it from a fast quasi-static passage: there the time domain is the weaker tool.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from ..errors import AssemblyError, GearError, InputError
from ..model import checks, statics
from ..model.frames import cross
from ..units import DEG
from .branches import closing_range

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


# ---------------------------------------------------------------------------------- inputs
@dataclass
class LinearRamp:
    """Parameter ``param`` going linearly from ``start`` to ``end`` between ``t0`` and
    ``t0 + duration`` (s), held constant before and after.  SI values (N, N*m)."""
    param: str
    start: float
    end: float
    duration: float
    t0: float = 0.0

    @classmethod
    def at_rate(cls, param: str, start: float, end: float, rate: float, t0: float = 0.0) -> "LinearRamp":
        """A ramp at |rate| units per second (N/s, N*m/s)."""
        return cls(param, start, end, abs(end - start) / abs(rate), t0)

    @property
    def rate(self) -> float:
        return (self.end - self.start) / self.duration

    def __call__(self, t: float) -> float:
        s = min(max((t - self.t0) / self.duration, 0.0), 1.0)
        return self.start + s * (self.end - self.start)

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration


# ---------------------------------------------------------------------------------- results
@dataclass
class Snap:
    """A fast jump of theta_ov.  Angles rad, times s, parameters SI."""
    t_start: float              # first crossing of |theta_dot| = snap_rate
    params_start: dict          # ramped parameters at t_start
    theta_start: float          # theta_ov at t_start
    theta_fold_side: float      # theta_ov at the last quiet point before the snap
    direction: int              # +1 up (towards above over-centre), -1 down
    peak_rate: float            # max |theta_dot| during the snap (rad/s)
    theta_end: float | None = None   # theta_ov where the motion is quiet again (or the stop)

    def as_dict(self) -> dict:
        return dict(t_start_s=self.t_start, params_start=dict(self.params_start),
                    overcentre_angle_start_deg=math.degrees(self.theta_start),
                    direction=self.direction, peak_rate_deg_s=math.degrees(self.peak_rate),
                    overcentre_angle_end_deg=None if self.theta_end is None else math.degrees(self.theta_end))


@dataclass
class Simulation:
    """A time history (t in s, theta_ov in rad, theta_dot in rad/s) with its events."""
    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    params: dict                     # ramped parameter name -> values at t
    snaps: list
    stop_contacts: list              # (t, theta_dot before impact) of every landing on the stop
    stop_releases: list              # t of every release from the stop
    on_stop_intervals: list          # (t_in, t_out) spent resting on the stop
    status: str                      # "end of schedule", "retracted", or a failure message
    n_rhs: int
    wall_time: float
    ramps: list = field(default_factory=list)

    def summary(self) -> str:
        lines = [f"simulation: {self.t[-1]:.3f} s, {len(self.t)} output points, {self.n_rhs} rhs evaluations, "
                 f"{self.wall_time:.2f} s wall; ended: {self.status}"]
        for s in self.snaps:
            ps = ", ".join(f"{k} = {v:.2f}" for k, v in s.params_start.items())
            lines.append(f"  snap {'up' if s.direction > 0 else 'down'} at t = {s.t_start:.3f} s ({ps}), "
                         f"theta_ov {math.degrees(s.theta_start):.2f} deg -> "
                         f"{'?' if s.theta_end is None else f'{math.degrees(s.theta_end):.2f}'} deg, "
                         f"peak {math.degrees(s.peak_rate):.1f} deg/s")
        for t_in, t_out in self.on_stop_intervals:
            lines.append(f"  on the stop from t = {t_in:.3f} s to {t_out:.3f} s")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------- dynamics
class GearDynamics:
    """Reduced (1-DOF, theta_ov) forward dynamics of a ``Gear``; see the module docstring.

    ``damping``: viscous damping at every tree joint, N*m*s/rad (a scalar or one per joint in
    ``gear.joint_names`` order).  ``stop``: apply the lock-link stop (theta_ov >= stop_angle).
    Holds the gear's Data as workspace (not thread-safe) and the last closed configuration as
    the seed of the next closure solve.
    """

    def __init__(self, gear, damping=2.0, stop: bool = True):
        self.gear = gear
        self.model, self.data = gear.model, gear.data
        self.nq = gear.nq
        c = np.broadcast_to(np.asarray(damping, float), (self.nq,)).copy()
        self.damping = c
        self.stop = stop
        self._e = gear.overcentre_gradient()           # d theta_ov / dq (constant)
        self._q = gear.assemble(theta_ov=0.0)          # seed for the closure Newton
        self._z = self.tangent(gear.closure_equations(self._q)[1])
        self.n_rhs = 0
        self._zero_lam = np.zeros(gear.nc)

    # -- the configuration curve
    def configuration(self, theta: float) -> tuple[np.ndarray, np.ndarray, list]:
        """(q, Jc, closure info) with the loops closed at theta_ov = theta (kinematics current)."""
        g = self.gear
        dth = theta - g.overcentre_angle(self._q)
        if abs(dth) > 5 * DEG:
            # a seed far from theta: walk there through assemble (steps <= 10 deg)
            q = g.assemble(theta_ov=theta, seed=self._q)
        else:
            q = self._q + self._z * dth          # first-order predictor along the curve
        q = g.with_overcentre_angle(q, theta)
        for _ in range(30):
            c, Jc, info = g.closure_equations(q)
            if float(np.max(np.abs(c))) < 1e-12:
                break
            A = np.vstack([Jc, self._e])
            q = q + np.linalg.solve(A, -np.concatenate([c, [0.0]]))
        else:
            raise AssemblyError(f"the loops do not close at theta_ov = {math.degrees(theta):.4f} deg")
        self._q = q
        self._z = self.tangent(Jc)
        return q, Jc, info

    def tangent(self, Jc: np.ndarray) -> np.ndarray:
        """z = dq/dtheta_ov: Jc z = 0, dtheta_ov/dq . z = 1."""
        A = np.vstack([Jc, self._e])
        rhs = np.zeros(A.shape[0])
        rhs[-1] = 1.0
        return np.linalg.solve(A, rhs)

    def _velocity_product(self, q, v, Jc, info) -> np.ndarray:
        """w = q_ddot at theta_ddot = 0: Jc w = -Jc_dot v, e.w = 0 (from the closure points'
        accelerations at zero joint acceleration)."""
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, v, np.zeros(self.nq))
        drift = np.empty(self.gear.nc)
        for cl, _dvec, _Jd, W, _Jw in info:
            a = self._point_accel(cl.end1) - self._point_accel(cl.end2)
            # the H loop keeps the two in-plane rows; its gap d is 0 on the manifold, so
            # d^2/dt^2 (W^T d) = W^T d_ddot (the terms with d and d_dot vanish)
            drift[cl.rows] = a if W is None else W.T @ a
        A = np.vstack([Jc, self._e])
        return np.linalg.solve(A, -np.concatenate([drift, [0.0]]))

    def _point_accel(self, spec) -> np.ndarray:
        """Classical (world) acceleration of a point fixed on a joint's body (after forwardKinematics
        with v and a)."""
        d = self.data
        Mj = d.oMi[spec.joint]
        vj, aj = d.v[spec.joint], d.a[spec.joint]       # spatial, local joint frame
        r = spec.body.translation
        v_lin = vj.linear + cross(vj.angular, r)
        a_lin = aj.linear + cross(aj.angular, r) + cross(vj.angular, v_lin)
        return Mj.rotation @ a_lin

    def terms(self, theta: float, theta_dot: float, p: np.ndarray) -> dict:
        """Every term of the reduced equation at (theta, theta_dot; p): generalized mass m
        (kg*m^2), force Q = -dV/dtheta (N*m), velocity term h (N*m), damping coefficient
        c (N*m*s/rad), and theta_ddot (rad/s^2) of the free motion."""
        self.n_rhs += 1
        m, d, g = self.model, self.data, self.gear
        q, Jc, info = self.configuration(theta)
        z = self._z
        Fq = g.residual(np.concatenate([q, self._zero_lam]), p)[: self.nq]   # dV/dq (recomputes kinematics)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        mass = float(z @ M @ z)
        Q = -float(z @ Fq)
        v = z * theta_dot
        if theta_dot != 0.0:
            w = self._velocity_product(q, v, Jc, info)
            grav = pin.computeGeneralizedGravity(m, d, q).copy()
            h = float(z @ (pin.rnea(m, d, q, v, w) - grav))
        else:
            h = 0.0
        cd = float(z @ (self.damping * z))
        acc = (Q - h - cd * theta_dot) / mass
        return dict(q=q, z=z, mass=mass, force=Q, velocity_term=h, damping=cd, theta_ddot=acc)

    def acceleration(self, theta: float, theta_dot: float, p: np.ndarray) -> float:
        return self.terms(theta, theta_dot, p)["theta_ddot"]

    def energy(self, theta: float, theta_dot: float, p: np.ndarray) -> float:
        """Kinetic + potential energy (J) at fixed parameters (potential from Gear.potential_energy)."""
        q, Jc, _ = self.configuration(theta)
        z = self.tangent(Jc)
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return 0.5 * float(z @ M @ z) * theta_dot ** 2 + self.gear.potential_energy(q, p)

    def constrained_acceleration(self, theta: float, theta_dot: float, p: np.ndarray,
                                 mu: float = 1e-6) -> np.ndarray:
        """q_ddot from Pinocchio's ``constraintDynamics`` with the two loops as 3-D point
        constraints (the redundant row of the planar loop handled by the proximal mu), at the
        same state (undamped): an independent check of the reduction.  Returns q_ddot (nq)."""
        m, g = self.model, self.gear
        q, Jc, _ = self.configuration(theta)
        z = self.tangent(Jc)
        v = z * theta_dot
        tau = -(g.residual(np.concatenate([q, self._zero_lam]), p)[: self.nq]
                - pin.computeGeneralizedGravity(m, self.data, q))    # applied generalized forces
        d = m.createData()
        rcms = pin.StdVec_RigidConstraintModel()
        rcds = pin.StdVec_RigidConstraintData()
        for cl in g.closures:
            rcm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, m, cl.end1.joint, cl.end1.body,
                                           cl.end2.joint, cl.end2.body, pin.ReferenceFrame.LOCAL)
            rcms.append(rcm)
            rcds.append(rcm.createData())
        pin.initConstraintDynamics(m, d, rcms, rcds)
        prox = pin.ProximalSettings(1e-14, mu, 50)
        return np.array(pin.constraintDynamics(m, d, q, v, tau, rcms, rcds, prox))

    # -- integration
    def simulate(self, theta0: float, ramps, t_end: float, p: np.ndarray | None = None,
                 theta_dot0: float = 0.0, snap_rate: float = 0.05, quiet_time: float = 1.0,
                 rtol: float = 1e-7, atol: float = 1e-9, max_step: float = np.inf, method: str = "RK45",
                 stop_at_retracted: bool = True, theta_max: float | None = None,
                 stop_at_snap: bool = False, theta_exit: float | None = None) -> Simulation:
        """Integrate from (theta0, theta_dot0) at t = 0 to t_end (s) with the parameters ``p``
        (default: the file's) overridden by ``ramps`` (a LinearRamp or a list of them).

        Ends early when the strut reaches the up-lock's angle (if ``stop_at_retracted``), when
        |theta_ov| exceeds ``theta_max`` (default: theta_ov leaves the range where the loops close,
        ``branches.closing_range``; past it theta_ov is no coordinate of the curve), or
        (``stop_at_snap``) when |theta_dot| first exceeds ``snap_rate``, or when theta_ov rises
        through ``theta_exit``.  ``snap_rate`` (rad/s) and ``quiet_time`` (s) define a snap
        (module docstring).  On the lock-link stop the state is held (inelastic landing) until
        the free acceleration turns positive.  Output points are the integrator's steps
        (``max_step`` bounds them).
        """
        g = self.gear
        theta0 = checks.number(theta0, "simulate: theta0 (rad)")
        theta_dot0 = checks.number(theta_dot0, "simulate: theta_dot0 (rad/s)")
        t_end = checks.positive(t_end, "simulate: t_end (s)")
        if theta_max is None:
            c_lo, c_hi = closing_range(g)
            th_lo, th_hi = c_lo + 0.1 * DEG, c_hi - 0.1 * DEG
        else:
            theta_max = checks.positive(theta_max, "simulate: theta_max (rad)")
            th_lo, th_hi = -theta_max, theta_max
        if not th_lo < theta0 < th_hi:
            raise InputError(f"simulate: theta0 = {math.degrees(theta0):.2f} deg is outside theta_ov = "
                             f"{math.degrees(th_lo):.2f}..{math.degrees(th_hi):.2f} deg (where the loops close)")
        ramps = [ramps] if isinstance(ramps, LinearRamp) else list(ramps)
        base = g.parameter_vector() if p is None else np.asarray(p, float).copy()
        idx = [(g.param_index(r.param), r) for r in ramps]
        roles = g.roles
        stop_angle = roles.stop_angle.value(base) if (self.stop and roles.stop_angle.present) else None
        t1_ret = roles.retracted_angle.value(base) if stop_at_retracted else math.inf

        def params(t):
            pv = base.copy()
            for i, r in idx:
                pv[i] = r(t)
            return pv

        def rhs(t, y):
            return [y[1], self.acceleration(y[0], y[1], params(t))]

        def ev_stop(t, y):
            return y[0] - stop_angle
        ev_stop.terminal, ev_stop.direction = True, -1

        def ev_retracted(t, y):
            return g.retraction_angle(self.configuration(y[0])[0]) - t1_ret
        ev_retracted.terminal, ev_retracted.direction = True, 1

        def ev_fast(t, y):
            return abs(y[1]) - snap_rate
        ev_fast.terminal, ev_fast.direction = True, 1

        def ev_range(t, y):
            return min(y[0] - th_lo, th_hi - y[0])
        ev_range.terminal = True

        def ev_exit(t, y):
            return y[0] - theta_exit
        ev_exit.terminal, ev_exit.direction = True, 1

        events = [ev_range]
        if theta_exit is not None:
            events.append(ev_exit)
        if stop_angle is not None:
            events.append(ev_stop)
        if stop_at_retracted:
            events.append(ev_retracted)
        if stop_at_snap:
            events.append(ev_fast)

        t0w = time.perf_counter()
        n0 = self.n_rhs
        ts, ys = [np.array([0.0])], [np.array([[theta0], [theta_dot0]])]
        contacts, releases, on_stop = [], [], []
        t, y = 0.0, np.array([theta0, theta_dot0], float)
        status = "end of schedule"
        first_snap = None
        if (stop_angle is not None and theta0 <= stop_angle + 1e-12
                and self.acceleration(stop_angle, 0.0, params(0.0)) <= 0):
            y = np.array([stop_angle, 0.0])
            t_rel = self._release_time(stop_angle, params, 0.0, t_end)
            on_stop.append((0.0, t_rel))
            tt = np.linspace(0.0, t_rel, 20)
            ts.append(tt[1:]); ys.append(np.vstack([np.full(19, stop_angle), np.zeros(19)]))
            t = t_rel
            if t_rel < t_end:
                releases.append(t_rel)
        while t < t_end:
            sol = solve_ivp(rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol, max_step=max_step,
                            events=events)
            if sol.status == -1:
                status = f"integration failed: {sol.message}"
                ts.append(sol.t[1:]); ys.append(sol.y[:, 1:])
                break
            ts.append(sol.t[1:]); ys.append(sol.y[:, 1:])
            t, y = float(sol.t[-1]), sol.y[:, -1].copy()
            if sol.status == 0:
                break
            hit = [k for k, e in enumerate(sol.t_events) if len(e)]
            ev = events[hit[0]]
            if ev is ev_range:
                status = f"theta_ov left {math.degrees(th_lo):.1f}..{math.degrees(th_hi):.1f} deg"
                break
            if ev is ev_exit:
                status = f"theta_ov passed {math.degrees(theta_exit):.1f} deg"
                break
            if stop_at_retracted and ev is ev_retracted:
                status = "retracted"
                break
            if stop_at_snap and ev is ev_fast:
                status = "snap"
                first_snap = (t, y.copy())
                break
            # landing on the stop: inelastic, then rest until the free acceleration turns positive
            contacts.append((t, float(y[1])))
            t_rel = self._release_time(stop_angle, params, t, t_end)
            on_stop.append((t, t_rel))
            tt = np.linspace(t, t_rel, 20)
            ts.append(tt[1:]); ys.append(np.vstack([np.full(19, stop_angle), np.zeros(19)]))
            t, y = t_rel, np.array([stop_angle, 0.0])
            if t_rel < t_end:
                releases.append(t_rel)
        T = np.concatenate(ts)
        Y = np.hstack(ys)
        sim = Simulation(T, Y[0], Y[1], {r.param: np.array([r(ti) for ti in T]) for r in ramps}, [],
                         contacts, releases, on_stop, status, self.n_rhs - n0, 0.0, ramps)
        names = [r.param for r in ramps]
        if first_snap is not None:
            tc, yc = first_snap
            pvc = params(tc)
            sim.snaps = [Snap(tc, {nm: float(pvc[g.param_index(nm)]) for nm in names}, float(yc[0]),
                              float(yc[0]), int(np.sign(yc[1])), abs(float(yc[1])), None)]
        else:
            sim.snaps = _find_snaps(sim, params, g, snap_rate, quiet_time, names)
        sim.wall_time = time.perf_counter() - t0w
        return sim

    def _release_time(self, stop_angle, params, t0, t_end, n=200) -> float:
        """First time after t0 when the free acceleration at the stop (theta_dot = 0) is positive."""
        f = lambda t: self.acceleration(stop_angle, 0.0, params(t))  # noqa: E731
        grid = np.linspace(t0, t_end, n + 1)
        prev = f(grid[0])
        for a, b in zip(grid[:-1], grid[1:]):
            fb = f(b)
            if prev <= 0 < fb:
                try:
                    return brentq(f, a, b, xtol=1e-9)
                except GearError:
                    raise
                except ValueError:          # f(a) re-evaluated a hair above 0: the release is at a
                    return a
            prev = fb
        return t_end


def _find_snaps(sim: Simulation, params, gear, snap_rate, quiet_time, names) -> list:
    """Snaps: upward crossings of |theta_dot| = snap_rate after at least quiet_time below it; each
    ends when |theta_dot| has stayed below snap_rate for quiet_time again (or on the stop)."""
    t, th, w = sim.t, sim.theta, np.abs(sim.theta_dot)
    n = len(t)
    fast = w > snap_rate
    snaps = []
    last_fast = -np.inf
    i = 1
    while i < n:
        if fast[i] and not fast[i - 1] and t[i] - last_fast >= quiet_time:
            f = (snap_rate - w[i - 1]) / (w[i] - w[i - 1])         # interpolated crossing
            tc = t[i - 1] + f * (t[i] - t[i - 1])
            thc = th[i - 1] + f * (th[i] - th[i - 1])
            pv = params(tc)
            j, lf = i, t[i]
            while j < n and t[j] - lf < quiet_time:
                if fast[j]:
                    lf = t[j]
                j += 1
            end = float(th[j - 1]) if j < n else None
            snaps.append(Snap(float(tc), {nm: float(pv[gear.param_index(nm)]) for nm in names}, float(thc),
                              float(th[i - 1]), int(np.sign(sim.theta_dot[i])), float(np.max(w[i:j])), end))
            last_fast, i = lf, j
            continue
        if fast[i]:
            last_fast = t[i]
        i += 1
    return snaps


# ---------------------------------------------------------------------------------- drivers
@dataclass
class RampResult:
    """One slow ramp of M_act at a fixed F_u, started on a stable equilibrium."""
    unlock_force: float
    rate: float                      # N*m/s (signed)
    moment_start: float
    theta_start: float
    snap_moment: float | None        # M_act at the first snap's start (N*m); None: no snap
    simulation: Simulation


def moment_ramp(gear, unlock_force: float, moment_start: float, moment_end: float, rate: float,
                theta_bracket: tuple[float, float], dyn: GearDynamics | None = None,
                p: np.ndarray | None = None, stop_after_snap: bool = True, pick: str | None = None,
                **sim_kw) -> RampResult:
    """Ramp M_act from ``moment_start`` to ``moment_end`` at ``rate`` (N*m/s, magnitude) with F_u
    held, starting on the stable equilibrium in ``theta_bracket`` (rad) with its quasi-static
    velocity; the first snap's start moment is the time-domain estimate of the fold.
    ``stop_after_snap`` ends the run at the snap's start (a fold search then costs one quasi-static
    approach); the run also ends when the strut is retracted (no snap: ``snap_moment`` None)."""
    unlock_force = checks.number(unlock_force, "moment_ramp: unlock_force (N)")
    moment_start = checks.number(moment_start, "moment_ramp: moment_start (N*m)")
    moment_end = checks.number(moment_end, "moment_ramp: moment_end (N*m)")
    rate = checks.positive(abs(checks.number(rate, "moment_ramp: rate (N*m/s)")), "moment_ramp: |rate| (N*m/s)")
    theta_bracket = tuple(checks.number(t, "moment_ramp: theta_bracket (rad)") for t in theta_bracket)
    dyn = GearDynamics(gear) if dyn is None else dyn
    roles = gear.roles
    M = roles.retraction_moment.name
    pv = gear.parameter_vector(base=p, **{roles.unlock_force.name: unlock_force, M: moment_start})
    if pick is None:
        pick = "first" if moment_end > moment_start else "last"
    th0 = statics.stable_equilibrium(gear, pv, *theta_bracket, n=40, pick=pick).theta_ov
    ramp = LinearRamp.at_rate(M, moment_start, moment_end, rate)
    # start on the quasi-static path: theta_dot0 = (dtheta/dM_act) * rate, with dtheta/dM_act =
    # (dtheta1/dtheta_ov) / k_red (the moment's generalized force along the curve over the reduced
    # stiffness); starting at rest would set off a free oscillation that a threshold can take for a snap
    h = 1e-6
    T = dyn.terms(th0, 0.0, pv)
    k_red = -(dyn.terms(th0 + h, 0.0, pv)["force"] - dyn.terms(th0 - h, 0.0, pv)["force"]) / (2 * h)
    thd0 = float(gear.retraction_gradient() @ T["z"]) / k_red * ramp.rate
    sim_kw.setdefault("theta_dot0", thd0)
    t_end = ramp.t_end
    sim_kw.setdefault("max_step", max(ramp.duration / 200.0, 1e-3))
    sim = dyn.simulate(th0, ramp, t_end, p=pv, stop_at_snap=stop_after_snap, **sim_kw)
    snap = sim.snaps[0].params_start[M] if sim.snaps else None
    return RampResult(float(unlock_force), ramp.rate, float(moment_start), th0, snap, sim)
