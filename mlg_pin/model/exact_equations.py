"""The exact model's equations: F(x; p) = 0 and its analytic Jacobian, from one Pinocchio pass.

A mixin of ``Gear`` (``mlg_pin.model.exact``, which builds the model, checks the file and
assembles configurations): the closure equations c(q), the generalized force balance, and dF/dx,
dF/dp in closed form (the state, the sign conventions and the batched evaluation are described
in ``exact``'s docstring).  It reads the constants ``BatchedPoints._init_batch`` set up once.
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import AssemblyError
from . import checks
from .parameter_derivatives import GeometricColumns
from .points import CROSS_MATRIX, POINT_VELOCITY, cross_matrix


class ExactEquations(GeometricColumns):
    """Mixin of ``Gear``: the loop closures, the equilibrium equations and their Jacobian (the
    geometric parameters' columns of dF/dp: ``GeometricColumns``)."""

    # ------------------------------------------------------------------ gravity
    def _init_gravity(self) -> None:
        """Gravity times the load factor (``<mlg:gravity load_factor>``): a constant scales it once;
        a parameter n is set on the Pinocchio model by each evaluation (``apply_gravity``), which
        every gravity term then reads (the equations, their derivatives, reactions, energy)."""
        desc = self.description
        self._gravity_unit = np.asarray(desc.gravity, float)
        lf = desc.gravity_load_factor
        self._load_index = None if lf is None or lf.parameter is None else self._pidx[lf.parameter]
        factor = lf.constant if lf is not None and lf.parameter is None else 1.0
        self.model.gravity = pin.Motion(self._gravity_unit * factor, np.zeros(3))

    def apply_gravity(self, p: np.ndarray) -> float | None:
        """Set the Pinocchio model's gravity to the file's times the load factor at the parameters
        p, and return that factor; None (nothing to set) if the file's load factor is not a
        parameter.  Each evaluation calls it (gravity is linear in the load factor)."""
        if self._load_index is None:
            return None
        n = float(p[self._load_index])
        self.model.gravity = pin.Motion(self._gravity_unit * n, np.zeros(3))
        return n

    # ------------------------------------------------------------------ closures
    def closure_error(self, q: np.ndarray) -> np.ndarray:
        """The closure equations c(q) (m) of every loop."""
        q = checks.configuration(self, q, "closure_error: q")
        pin.forwardKinematics(self.model, self.data, q)
        return self._closures(need_jac=False)[0]

    def closure_equations(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """c(q) (m), its Jacobian Jc (nc x nq) and per-closure data (closure, gap, gap Jacobian,
        world basis W or None, basis joint's angular Jacobian or None)."""
        q = checks.configuration(self, q, "closure_equations: q")
        pin.computeJointJacobians(self.model, self.data, q)
        return self._closures(need_jac=True)

    def _closures(self, need_jac=True):
        """c, Jc and the per-closure data of ``closure_equations`` (kinematics must be current:
        ``computeJointJacobians`` if ``need_jac``, else forward kinematics)."""
        Y = self._M_closure_points @ self._placements()
        P1 = Y[self._y_points.start:].reshape(-1, 4)
        D = P1[0::2, :3] - P1[1::2, :3]
        c = np.empty(self.nc)
        if not need_jac:
            self._closure_rows(Y, D, None, c, None)
            return c, None, []
        Jp = self._points_jacobian(P1)
        Jd = Jp[0::2] - Jp[1::2]
        Jc = np.empty((self.nc, self.nq))
        self._closure_rows(Y, D, Jd, c, Jc)
        W = self.data.J[3:]
        info = [(cl, D[i], Jd[i], None, None) if b is None else (cl, D[i], Jd[i], Y[b].reshape(2, 3).T, W * Sb)
                for cl, (_, i, b, _), Sb in zip(self.closures, self._closure_batch, self._closure_info_support)]
        return c, Jc, info

    def _closure_rows(self, Y, D, Jd, c, Jc) -> None:
        """Write the closures' c and (with Jd) Jc from the pair gaps D and their Jacobians Jd."""
        for rows, i, b, v in self._closure_batch:
            if b is None:
                c[rows] = D[i]
                if Jd is not None:
                    Jc[rows] = Jd[i]
            else:
                WbT = Y[b].reshape(2, 3)        # the kept directions (rows), world
                c[rows] = WbT @ D[i]
                if Jd is not None:
                    # d(W^T d) = W^T (dd + d x omega_b): the virtual pair's Jd (see _init_batch)
                    Jc[rows] = WbT @ (Jd[i] + Jd[v])

    def _points_jacobian(self, P1: np.ndarray) -> np.ndarray:
        """Position Jacobians (n, 3, nq) of the first n evaluation points, at P1 (n, 4: their
        world positions and a 1); joint Jacobians current."""
        # dp/dq_i = v_i + w_i x p = [I | -[p]x] (v_i; w_i), (v_i, w_i) = data.J's world-frame
        # column (v_i at the world origin): one 2-D product for all points, then zero where
        # q_i does not move the point
        n = len(P1)
        return (((P1 @ POINT_VELOCITY).reshape(3 * n, 6) @ self.data.J)
                * self._pt_support_rows[: 3 * n]).reshape(n, 3, -1)

    # ------------------------------------------------------------------ equilibrium equations
    def residual(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """F(x; p): generalized force balance (nq rows, N*m or N) and closures (nc rows, m), of
        the gear at p's geometry (``at``)."""
        if self._geo_idx.size:
            m = self.at(p)
            if m is not self:
                return m.residual(x, p)
        return self._evaluate(x, p, False)[0]

    def jacobian(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dx, dF/dp), analytic: Pinocchio's gravity derivatives, and the points' second
        derivatives in closed form from the joint Jacobians (``_evaluate``); a geometric
        parameter's column exact if asked for (``differentiating``), else NaN."""
        _, Jx, Jp = self.residual_and_jacobian(x, p)
        return Jx, Jp

    def residual_and_jacobian(self, x, p):
        if self._geo_idx.size:
            m = self.at(p)
            if m is not self:
                return m.residual_and_jacobian(x, p)
            F, Jx, Jp = self._evaluate(x, p, True)
            self._geometric_columns(x, np.asarray(p, float), Jp)
            return F, Jx, Jp
        return self._evaluate(x, p, True)

    def _evaluate(self, x, p, jacobian: bool):
        """F(x; p) and, with ``jacobian``, dF/dx and dF/dp, from one Pinocchio pass.

        Second derivatives of a point p fixed on a body of a revolute/prismatic chain, with
        (v_i, w_i) the world joint Jacobian columns: d/dq_j (dp/dq_i) = w_a x dp/dq_b, a and b
        the earlier and later of i, j in the chain (the later joint moves p, the earlier one
        turns everything after it).  Contracted with the point's force f in F, f.(w_a x dp/dq_b)
        = -w_a.(f x dp/dq_b): one matrix product for all points at once, kept for a <= b and
        mirrored.  An attachment distance s is a coordinate after all of q that moves its point
        along the line t (dp/ds = t, no rotation), so dF/ds is the (q, s) block of the same
        second derivatives."""
        x = np.asarray(x, float)
        try:                                    # lengths only: this is the Newton iterations' hot path
            sized = len(x) == self.nx and len(p) == self._n_par
        except TypeError:
            sized = False
        if not sized:
            checks.lengths(self, x, p, "the equilibrium equations")
        nq = self.nq
        q = x[:nq]
        lam = x[nq:]
        m, d = self.model, self.data
        pext = self._pext
        pext[: self._n_par] = p
        load = None if self._load_index is None else self.apply_gravity(p)
        pin.computeJointJacobians(m, d, q)
        if load is not None and jacobian:
            g_unit = self._unit_gravity_terms(q, load)
        g = pin.computeGeneralizedGravity(m, d, q)
        X = self._X_view
        if X is None or d is not self._views_of:
            X = self._placements()
        Y = self._M_points @ X
        P1 = (Y[self._y_points] + pext[self._pt_src4] * Y[self._y_dirs]).reshape(-1, 4)
        Jp = self._points_jacobian(P1)
        D = P1[0::2, :3] - P1[1::2, :3]         # pair gaps: closure end1 - end2, element a - b
        Jd = Jp[0::2] - Jp[1::2]
        F = np.empty(self.nx)
        Jc = np.empty((self.nc, nq))
        self._closure_rows(Y, D, Jd, F[nq:], Jc)

        # force elements: length l, unit u (end b to end a), dl/dq = u . (Jp_a - Jp_b)
        De, Jde = D[self._el_pairs], Jd[self._el_pairs]
        length = np.sqrt(np.add.reduce(De * De, 1))
        if not np.minimum.reduce(length, initial=math.inf) >= 1e-9:     # (or NaN: F is then not finite)
            short = length < 1e-9
            if short.any():
                raise AssemblyError(f"the two ends of '{self._el_names[int(np.argmax(short))]}' coincide: "
                                    f"its direction is undefined")
        k = pext[self._el_k]
        stretch = length - pext[self._el_l0]
        phi = k * stretch - self._el_sign * pext[self._el_f]
        phi_u = (phi / length)[:, None] * De    # phi dl/dq = (phi u) . Jd

        F[:nq] = g - Jc.T @ lam + phi_u.ravel() @ Jde.reshape(-1, nq)
        for qi, src in self._moment_rows:
            F[qi] -= pext[src]
        if not math.isfinite(np.add.reduce(F)) and not np.all(np.isfinite(F)):
            bad = checks.not_finite(x, p, self.param_names)
            raise AssemblyError("the equilibrium equations are not finite at this state"
                                + (f" ({bad} is not finite)" if bad else ""))
        if not jacobian:
            return F, None, None

        # --- dF/dx.  dF_q/dq = dg/dq + every point's second derivatives weighted by its force in
        # F (-/+ the closure force on a closure's ends, +/- phi u on an element's) + the
        # elements' phi' Jl Jl^T + phi/l Jd^T (I - u u^T) Jd + the planar closures' turning
        # basis: along lam their rows' Hessian is mu.Hd + d.H_mu + Jmu^T Jd + Jd^T Jmu, with
        # mu = W lam, Jmu = d mu/dq (columns w_i x mu) and H_mu of a point's form (w_a x
        # Jmu_b): a pseudo-point with Jacobian Jmu and weight -d.  Columns nq.. are the
        # attachment distances (an attachment point's column is its line t).
        W = d.J[3:]
        natt = len(self._att_pt)
        nqe = nq + natt
        if natt:
            JpE = np.zeros((len(Jp), 3, nqe))
            JpE[:, :, :nq] = Jp
            JpE[self._att_pt, :, self._att_cols] = Y[self._att_t_index].reshape(natt, 3)
            Jd = JpE[0::2] - JpE[1::2]
            Jde = Jd[self._el_pairs]
            WE = np.zeros((3, nqe))
            WE[:, :nq] = W
        else:
            JpE, WE = Jp, W
        u = De / length[:, None]
        Jl = (u[:, None, :] @ Jde)[:, 0, :]
        c_l = phi / length
        npair = len(D)
        pw = np.zeros((npair + len(self._planar_batch), 3))
        pw[self._el_pairs] = phi_u
        for rows, i, b, _ in self._closure_batch:
            if b is None:
                pw[i] = -lam[rows]
        # every symmetric term and the point terms as one product A^T B of stacked blocks
        A = [(Jde * c_l[:, None, None]).reshape(-1, nqe), Jl * (k - c_l)[:, None]]
        B = [Jde.reshape(-1, nqe), Jl]
        Jh = [JpE]
        for r, (rows, i, b, Sb) in enumerate(self._planar_batch):
            mu = lam[rows] @ Y[b].reshape(2, 3)
            pw[i] = -mu
            pw[npair + r] = D[i]
            Jmu = -((mu @ CROSS_MATRIX).reshape(3, 3) @ WE) * Sb
            Jh.append(Jmu[None])
            A += [-Jmu, -Jd[i]]
            B += [Jd[i], Jmu]
        w = self._w_map @ pw
        A.append(-(WE * self._hess_support3).reshape(-1, nqe))
        B.append((cross_matrix(w) @ (np.concatenate(Jh) if len(Jh) > 1 else JpE)).reshape(-1, nqe))
        G = np.concatenate(A).T @ np.concatenate(B)
        Jx = np.zeros((self.nx, self.nx))
        # the point terms are in G's upper triangle (a <= b); the other terms are symmetric
        np.add(pin.computeGeneralizedGravityDerivatives(m, d, q), G.ravel()[self._sym_index], out=Jx[:nq, :nq])
        np.negative(Jc.T, out=Jx[:nq, nq:])
        Jx[nq:, :nq] = Jc

        # --- dF/dp: the moments' constant -1; (dphi/dp) dl/dq for a stiffness (l - l0), free
        # length (-k) or force (-s); an attachment distance's column of G
        Jp_out = self._Jp_moments.copy()
        if len(self._con_pick):
            pick = np.concatenate([stretch, -k, -self._el_sign])[self._con_pick]
            Jp_out[:nq] += Jl[self._con_elem, :nq].T @ (pick[:, None] * self._con_onehot)
        if natt:
            Jp_out[:nq] += G[:nq, nq:] @ self._att_onehot
        if load is not None:
            Jp_out[:nq, self._load_index] += g_unit
        return F, Jx, Jp_out

    def _unit_gravity_terms(self, q: np.ndarray, load: float) -> np.ndarray:
        """dF/dn of the load factor n: the generalized gravity at the file's gravity (n = 1), since
        gravity is linear in n; the model's gravity is left at ``load`` times the file's."""
        m = self.model
        m.gravity = pin.Motion(self._gravity_unit, np.zeros(3))
        out = pin.computeGeneralizedGravity(m, self.data, q).copy()
        m.gravity = pin.Motion(self._gravity_unit * load, np.zeros(3))
        return out
