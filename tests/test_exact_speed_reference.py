"""Frozen reference: the exact model's evaluation as it was before the batched evaluation (issue
10, part 6), so that tests/test_exact_speed.py can check that the fast model gives the same
numbers.  It holds no tests.  Do not "fix" or speed up this file: its value is that it does not
change.

``Gear`` here is the package's ``Gear`` with every method that the batched evaluation rewrote
put back as it was (kept verbatim from ``mlg_pin/model/exact.py`` at commit 589464d): the
closures, the residual and its Jacobian from Pinocchio's per-point
frame Jacobians and kinematic Hessians, and the closure Newton.  What the rewrite left unchanged
(construction, observables, the elements' geometry, the assembly walk) is inherited, not
copied.
"""
from __future__ import annotations


import numpy as np
import pinocchio as pin

from mlg_pin.errors import AssemblyError
from mlg_pin.model import exact
from mlg_pin.model.points import BodyPoint, Closure, ElementEnds  # noqa: F401  (the annotations below)

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_I3 = np.eye(3)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors, or for the columns of a 3 x n matrix b (np.cross is slow on tiny arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _hessian(h) -> np.ndarray:
    # Pinocchio hands back Eigen column-major data labelled C-contiguous (PINOCCHIO-NOTES 3).
    h = np.asarray(h)
    return h.reshape(-1).reshape(h.shape, order="F")


class Gear(exact.Gear):
    """``mlg_pin.model.exact.Gear`` evaluated the way it was before issue 10, part 6."""

    def _kinematics(self, q: np.ndarray) -> None:
        pin.computeJointJacobians(self.model, self.data, q)

    def closure_error(self, q: np.ndarray) -> np.ndarray:
        """The closure equations c(q) (m) of every loop."""
        pin.forwardKinematics(self.model, self.data, q)
        return self._closures(q, need_jac=False)[0]

    def closure_equations(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """c(q) (m), its Jacobian Jc (nc x nq) and per-closure data (closure, gap, gap Jacobian,
        world basis W or None, basis joint's angular Jacobian or None)."""
        pin.computeJointJacobians(self.model, self.data, q)
        return self._closures(q, need_jac=True)

    def _closures(self, q, need_jac=True):
        """c, Jc and the per-closure data needed for second derivatives (kinematics must be current)."""
        c = np.empty(self.nc)
        Jc = np.empty((self.nc, self.nq)) if need_jac else None
        info = []
        for cl in self.closures:
            p1, p2 = self._pos(cl.end1), self._pos(cl.end2)
            d = p1 - p2
            if cl.basis is None:
                c[cl.rows] = d
                if need_jac:
                    Jd = self._jac(cl.end1) - self._jac(cl.end2)
                    Jc[cl.rows] = Jd
                    info.append((cl, d, Jd, None, None))
            else:
                W = self.data.oMi[cl.basis_joint].rotation @ cl.basis   # in-plane directions, world
                c[cl.rows] = W.T @ d
                if need_jac:
                    Jd = self._jac(cl.end1) - self._jac(cl.end2)
                    Jw = pin.getJointJacobian(self.model, self.data, cl.basis_joint, LWA)[3:]
                    # d(w.d) = (w x d).omega + w.dd   (w turns with the joint frame)
                    Jc[cl.rows] = W.T @ Jd + np.vstack([_cross(W[:, 0], d), _cross(W[:, 1], d)]) @ Jw
                    info.append((cl, d, Jd, W, Jw))
        return c, Jc, info

    def residual(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """F(x; p): generalized force balance (nq rows, N*m or N) and closures (nc rows, m)."""
        return self._evaluate(x, p, jacobian=False)[0]

    def jacobian(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dx, dF/dp), analytic, from Pinocchio's gravity derivatives and kinematic Hessians."""
        _, Jx, Jp = self._evaluate(x, p, jacobian=True)
        return Jx, Jp

    def residual_and_jacobian(self, x, p):
        return self._evaluate(x, p, jacobian=True)

    def _evaluate(self, x, p, jacobian: bool):
        x = np.asarray(x, float)
        p = np.asarray(p, float)
        nq = self.nq
        q, lam = x[:nq], x[nq:]
        m, d = self.model, self.data
        vals = self._values(p)
        self._kinematics(q)
        g = pin.computeGeneralizedGravity(m, d, q)
        if jacobian:
            pin.computeJointKinematicHessians(m, d)
        c, Jc, cinfo = self._closures(q, need_jac=True)
        Fq = g - Jc.T @ lam
        if jacobian:
            Kq = pin.computeGeneralizedGravityDerivatives(m, d, q).copy()
            Jp = np.zeros((self.nx, len(p)))
            self._closure_second_derivatives(Kq, lam, cinfo)

        for tp in self._springs:
            e = tp.elem
            k, l0 = e.stiffness.resolve(vals), e.free_length.resolve(vals)
            geo = self._element_geometry(tp, vals, jacobian)
            tension = k * (geo["l"] - l0)
            Fq += tension * geo["Jl"]
            if jacobian:
                Kq += k * np.outer(geo["Jl"], geo["Jl"]) + tension * geo["Hl"]
                if e.stiffness.parameter:
                    Jp[:nq, self._pidx[e.stiffness.parameter]] += (geo["l"] - l0) * geo["Jl"]
                if e.free_length.parameter:
                    Jp[:nq, self._pidx[e.free_length.parameter]] += -k * geo["Jl"]
                self._attachment_param_derivs(Jp, tp, geo, dl_coeff=k, jl_coeff=tension)

        for tp in self._actuators:
            e = tp.elem
            f = tp.sign * e.force.resolve(vals)
            geo = self._element_geometry(tp, vals, jacobian)
            Fq -= f * geo["Jl"]
            if jacobian:
                Kq -= f * geo["Hl"]
                if e.force.parameter:
                    Jp[:nq, self._pidx[e.force.parameter]] += -tp.sign * geo["Jl"]
                self._attachment_param_derivs(Jp, tp, geo, dl_coeff=0.0, jl_coeff=-f)

        for qi, ref in self._moments:
            Fq[qi] -= ref.resolve(vals)
            if jacobian and ref.parameter:
                Jp[qi, self._pidx[ref.parameter]] += -1.0

        F = np.concatenate([Fq, c])
        if not np.all(np.isfinite(F)):
            raise AssemblyError("the equilibrium equations are not finite at this state")
        if not jacobian:
            return F, None, None
        Jx = np.zeros((self.nx, self.nx))
        Jx[:nq, :nq] = Kq
        Jx[:nq, nq:] = -Jc.T
        Jx[nq:, :nq] = Jc
        return F, Jx, Jp

    def _closure_second_derivatives(self, Kq, lam, cinfo):
        """Kq -= d(Jc^T lam)/dq, closure by closure."""
        m, d = self.model, self.data
        for cl, dvec, Jd, W, Jw in cinfo:
            lm = lam[cl.rows]
            Hd = self._hess(cl.end1) - self._hess(cl.end2)
            if W is None:
                Kq -= np.einsum("a,aik->ik", lm, Hd)
                continue
            # Jc^T lam = Jd^T mu + Jw^T (mu x d),  mu = W lam turning with the basis joint's frame
            mu = W @ lm
            Hw = _hessian(pin.getJointKinematicHessian(m, d, cl.basis_joint, LWA))[3:]
            Mu = -_cross(mu, Jw)                      # columns: d mu / dq_k = omega_k x mu
            K = (np.einsum("a,aik->ik", _cross(mu, dvec), Hw)
                 + Jw.T @ (_cross(mu, Jd) - _cross(dvec, Mu))
                 + np.einsum("a,aik->ik", mu, Hd)
                 + Jd.T @ Mu)
            Kq -= K

    def _attachment_param_derivs(self, Jp, tp, geo, dl_coeff, jl_coeff):
        """Columns of dF/dp for attachment-distance parameters of one element.

        The element contributes ``phi(l) * dl/dq`` with ``phi = k (l - l0)`` (spring) or ``-s F``
        (actuator); moving an end by ``t ds`` along the link changes l and dl/dq.
        """
        nq = self.nq
        for end_i, (att, spec) in enumerate(zip(tp.elem.ends, tp.ends)):
            name = att.distance.parameter
            if name is None:
                continue
            sgn = 1.0 if end_i == 0 else -1.0
            R = self.data.oMi[spec.joint].rotation @ spec.body.rotation
            t = R @ att.direction                                 # d p_end / ds, world
            Jw = pin.getJointJacobian(self.model, self.data, spec.joint, LWA)[3:]
            dd = sgn * t
            dJd = -sgn * _cross(t, Jw)                            # d J_point / ds
            u, length, Jd = geo["u"], geo["l"], geo["Jd"]
            dl = float(u @ dd)
            du = (dd - u * dl) / length
            dJl = u @ dJd + du @ Jd
            Jp[:nq, self._pidx[name]] += dl_coeff * dl * geo["Jl"] + jl_coeff * dJl

    def _newton_closure(self, q, row, value, idx, tol, max_iter, what):
        q = q.copy()
        q[idx] = value
        norm0 = None
        for it in range(max_iter):
            pin.computeJointJacobians(self.model, self.data, q)
            c, Jc, _ = self._closures(q)
            err = float(np.linalg.norm(c))
            if norm0 is None:
                norm0 = err
            if err < tol:
                return q
            A = np.vstack([Jc, row])
            rhs = -np.concatenate([c, [0.0]])
            try:
                dq = np.linalg.solve(A, rhs)
            except np.linalg.LinAlgError:
                dq = np.linalg.lstsq(A, rhs, rcond=None)[0]
            # damp large steps: a Newton step of more than ~0.3 rad has left the local model
            s = float(np.max(np.abs(dq)))
            if s > 0.3:
                dq *= 0.3 / s
            q += dq
            if not np.all(np.isfinite(q)):
                break
        raise AssemblyError(f"the loops do not close at {what}: closure error {err:.3g} m after "
                            f"{max_iter} Newton steps (does the geometry reach this state?)")
