"""The paper's own formulation (Yin et al., J. Aircraft 54(6), 2017, eqs. 1-14 and appendix),
transcribed as a reference model with the same interface as ``mlg_pin.model.exact.Gear``.

Why a second model: the paper does not work with the 3-D points.  It maps A, B, H into a local
side-stay frame ``T_g-l = T_theta1 . T'_g-l`` (eqs. 1-4), puts every link at local x = 0 and
writes planar constraints (eq. 5) and force balances (eqs. 6-13) in that frame.  The frame's x
axis is about 5 deg off the true normal of the plane OAB and eq. 3's rotation angle ``eta`` is
unsigned, so the paper's numbers differ from the exact rigid-body model (``Gear``); this module
reproduces them with the paper's equations so that each difference can be explained.

State ``x`` (33 unknowns, the paper's own):
    x[0:20]  = (X1, Y1, Z1, theta1, x2, y2, z2, theta2, ..., x5, y5, z5, theta5): link 1 (strut) in
               global coordinates, links 2..5 in the local frame; (x_i, y_i, z_i) is the CG,
               theta_i the angle of link i from the local y axis towards z.
    x[20:33] = the 13 internal forces kept by the paper (appendix column order, force on the
               first-named link by the second, local frame, N):
               F2RA_x, F24_y, F24_z, F23_y, F23_z, F31_x, F31_y, F31_z, F45_y, F45_z, F51_x, F51_y, F51_z.
Equations ``F(x; p)`` (33 rows): the 19 geometric constraints of eq. 5 (m, rad) and the 14
balances of eq. 14 (N, N*m): 10 planar balances of links 2-5 (eq. 6, link 2 only its moment
about A because the ground force at A is eliminated), 3 x-direction balances (eq. 13) and the
strut moment (eq. 9 with eqs. 10-12).  ``M_act`` and ``F_u`` are inputs (parameters).

Link axes (eq. 5): e_i = (cos theta_i, sin theta_i) in (y, z).  Link 2 runs A -> knee, link 3
knee -> B, link 4 E -> P (so P = c4 + l4/2 e4), link 5 H -> E.  The paper's theta4 - theta5 is the
angle from the upper lock link (H -> E) to the lower one (E -> P) about the local +x axis (within
5 deg of A x B).  ``overcentre_angle`` returns ``ov_sign * (theta4 - theta5)``, ov_sign = +-1 the sign
of the URDF's lock-knee axis along local x, so that it is measured like ``Gear.overcentre_angle``
(the bundled file points the knee axis along -(A x B): ov_sign = -1, positive above over-centre).

Reconstructions where the OCR'd text is garbled or silent (each also commented where it is used):
eq. 5 row 13 "x4" is y4 and rows 13-14 use l24 (not l24/2, appendix C1, C2); row 19 "z3" is z5;
appendix row 11 is the x force balance F2RA_x + sum m_i g^x + F31_x + F51_x = 0; the appendix
matrix's right-hand side B is rebuilt as the gravity, spring and actuator terms of each balance;
eq. 13's arms: signed distances from the line OB (local (y, z) of B) and the local z (the paper's
"distance to OA"); t = T^-1 = T^T; the unlock force's direction (push or pull) from the URDF.

Every number comes from the URDF through ``mlg_pin.description``: lengths are distances between
joint origins, A, B(0), H(0) loop/joint points in the zero pose, C and l1 the strut's inertial
origin, l24/beta24 the lock joint P relative to the centre of link 2, the Euler angles of T'_g-l
``<mlg:paper_frame>``, and the spring/actuator ends the same ``<mlg:end>`` elements as the exact
model, mapped onto each link's axis coordinates.

Two writings of the same equations: ``paper_equations`` is the transcription (numpy,
differentiable by complex step: ``_jacobian_complex_step``); ``residual``, ``jacobian`` and
``assemble`` use ``paper_fast`` (``_evaluate``, ``_frame_at``) and ``_closure`` here, the same
expressions on Python floats with analytic derivatives, ~8x cheaper, equal to rounding
(tests/test_paper_speed.py).  Complex or non-finite input goes to the transcription.
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..errors import AssemblyError, GearFileError, InputError, ParameterError
from . import checks
from .bundled import bundled_urdf
from .description import GearDescription, load_description
from .paper_equations import FORCE_NAMES, GEOMETRY_NAMES, euler_xyz  # noqa: F401  (the model's public names)
from .paper_equations import (N_FORCE, N_GEOMETRY, THETA_INDEX, PaperEquations, in_plane_direction,
                              in_plane_normal)
from .paper_fast import PaperFastEvaluation
from .protocol import NamedParameters

_COMPLEX_STEP = 1e-30          # the complex step's size: no cancellation error, so it can be tiny


class PaperModel(NamedParameters, PaperEquations, PaperFastEvaluation):
    """The paper's equations 1-14 on the geometry of a gear URDF (``mlg_pin.model.protocol.Model``,
    like ``Gear``)."""

    geometry_rows = slice(0, 19)         # eq. 5
    force_rows = slice(19, 33)           # eq. 14
    _LINK4_MOMENT, _LINK5_MOMENT = 19 + 6, 19 + 9   # rows: link 4 about P, link 5 about E

    # ------------------------------------------------------------------ construction
    def __init__(self, description: GearDescription):
        self.description = desc = description
        if desc.paper_frame_euler is None:
            raise GearFileError(f"{desc.path}: the paper's formulation needs <mlg:paper_frame euler=...>")
        if desc.gravity_load_factor is not None:
            raise GearFileError(f"{desc.path}: the paper's formulation has no gravity load factor "
                                f"(<mlg:gravity load_factor>): use the exact model")
        self.T_prime = euler_xyz(*desc.paper_frame_euler)
        oc = desc.overcentre
        pj = desc.parent_joint_of
        # link roles, from the structure of the file (not from names)
        self.link4, self.link5 = oc.lower_link, oc.upper_link
        lock_joint = desc.joints[pj[self.link4]]
        self.link2 = lock_joint.parent
        loop_H = next((lp for lp in desc.loops if self.link5 in (lp.link1, lp.link2)), None)
        if loop_H is None:
            raise GearFileError(f"{desc.path}: no loop_joint closes the upper lock link '{self.link5}'")
        loop_B = next((lp for lp in desc.loops if lp is not loop_H), None)
        if loop_B is None:
            raise GearFileError(f"{desc.path}: the paper's formulation needs the side-stay loop B")
        if not desc.joint_moments:
            raise GearFileError(f"{desc.path}: the paper's formulation needs the retraction moment")
        self.strut = desc.joints[desc.joint_moments[0].joint].child

        def loop_end(lp, link):
            if lp.link1 == link:
                return lp.placement1[0], lp.link2, lp.placement2[0]
            if lp.link2 == link:
                return lp.placement2[0], lp.link1, lp.placement1[0]
            raise GearFileError(f"{desc.path}: loop '{lp.name}' has no end on '{link}'")

        self.link3 = loop_B.link1 if loop_B.link2 == self.strut else loop_B.link2
        if desc.joints[pj[self.link3]].parent != self.link2:
            raise GearFileError(f"{desc.path}: the lower side-stay must hang from the upper side-stay")
        b_on3, other, b_on1 = loop_end(loop_B, self.link3)
        h_on5, other5, h_on1 = loop_end(loop_H, self.link5)
        if other != self.strut or other5 != self.strut:
            raise GearFileError(f"{desc.path}: loops B and H must close on the strut '{self.strut}'")
        self.links = {1: self.strut, 2: self.link2, 3: self.link3, 4: self.link4, 5: self.link5}

        pz = desc.point_zero
        A = desc.link_placement_zero(self.link2)[1]          # universal joint A (link 2 origin)
        knee = desc.link_placement_zero(self.link3)[1]
        B0 = pz(self.strut, b_on1)
        H0 = pz(self.strut, h_on1)
        P0 = desc.link_placement_zero(self.link4)[1]
        E0 = desc.link_placement_zero(self.link5)[1]
        self.A, self.B0, self.H0 = A, B0, H0
        # lengths = distances between joint origins (Table 1's l2..l5)
        self.l2 = float(np.linalg.norm(knee - A))
        self.l3 = float(np.linalg.norm(pz(self.link3, b_on3) - knee))
        self.l4 = float(np.linalg.norm(E0 - P0))
        self.l5 = float(np.linalg.norm(pz(self.link5, h_on5) - E0))

        hinge = desc.joints[desc.joint_moments[0].joint]
        if not np.allclose(hinge.axis, [-1.0, 0.0, 0.0], atol=1e-9):
            raise GearFileError(f"{desc.path}: the paper's formulation needs the strut hinge along -X "
                                f"(positive theta1 retracts), got axis {hinge.axis}")
        com1 = pz(self.strut, desc.links[self.strut].com)
        if abs(com1[1]) > 1e-9:
            raise GearFileError(f"{desc.path}: the paper puts the strut CG at Y = 0 when theta1 = 0")
        self.C = float(-com1[0])                  # eq. 5 row 1: X1 = -C
        self.l1 = float(math.hypot(com1[1], com1[2]))
        self.masses = {i: desc.links[self.links[i]].mass for i in range(1, 6)}
        self.gravity = np.asarray(desc.gravity, float)

        # the exact side-stay plane at theta1 = 0, oriented like the paper's local x axis
        n = np.cross(A, B0)
        n /= np.linalg.norm(n)
        if n @ self.T_prime[0] < 0:
            n = -n
        self._n0_exact = n
        # zero-pose endpoints and axes of links 2..5 in world coordinates (paper's directions)
        ends = {2: (A, knee), 3: (knee, pz(self.link3, b_on3)), 4: (E0, P0), 5: (pz(self.link5, h_on5), E0)}
        self._axis0 = {}
        for i, (s, t) in ends.items():
            c = pz(self.links[i], desc.links[self.links[i]].com)
            if np.linalg.norm(c - 0.5 * (s + t)) > 1e-5:
                raise GearFileError(f"{desc.path}: the paper puts the CG of '{self.links[i]}' at the link "
                                    f"centre; the URDF has it {np.linalg.norm(c - 0.5 * (s + t)):.3g} m away")
            e = (t - s) / np.linalg.norm(t - s)
            self._axis0[i] = (0.5 * (s + t), e, np.cross(n, e))
        # P relative to the centre of link 2 (appendix C1, C2): l24 at beta24 from the link axis
        c2, e2, f2 = self._axis0[2]
        self.l24 = float(np.linalg.norm(P0 - c2))
        self.beta24 = float(math.atan2((P0 - c2) @ f2, (P0 - c2) @ e2))

        self._init_parameters()
        self._elements = [self._element(e) for e in desc.springs + desc.actuators]
        self._moment = desc.joint_moments[0].moment
        # theta4 - theta5 is measured about the local +x axis (eq. 5: e = (cos, sin) in (y, z)); the
        # project measures theta_ov about the lock knee's axis as the URDF orients it.  sigma maps
        # one onto the other (the bundled file points the knee axis along -(A x B): sigma = -1).
        knee = desc.joints[oc.knee]
        axis = desc.link_placement_zero(knee.parent)[0] @ knee.axis
        self.ov_sign = 1.0 if axis @ self.T_prime[0] > 0 else -1.0
        self.nq = N_GEOMETRY
        self.nx = N_GEOMETRY + N_FORCE
        self._prepare_evaluation()

    def _link_number(self, link: str) -> int:
        for i, ln in self.links.items():
            if ln == link and i >= 2:
                return i
        raise GearFileError(f"{self.description.path}: the paper's formulation has force elements "
                            f"only on the side-stays and lock links, not on '{link}'")

    def _element(self, e):
        """Map both <mlg:end>s onto (link number, CG-relative axis coordinates of 'from', unit
        direction in axis coordinates, distance ref): point = c_i + (a, b) in (e_i, e_i-perp)."""
        ends = []
        for att in e.ends:
            i = self._link_number(att.link)
            R, p0 = self.description.link_placement_zero(att.link)
            c, ex, fx = self._axis0[i]
            o = p0 + R @ att.origin - c
            d = R @ att.direction
            ab0 = np.array([o @ ex, o @ fx])
            dab = np.array([d @ ex, d @ fx])
            # the file's 7-digit coordinates leave the lock knee ~1e-5 m off the plane
            if abs(o @ self._n0_exact) > 1e-4 or abs(d @ self._n0_exact) > 1e-4:
                raise GearFileError(f"{self.description.path}: end of '{e.name}' on '{att.link}' is off "
                                    f"the side-stay plane: the paper's formulation is planar")
            ends.append((i, ab0, dab / np.linalg.norm(dab), att.distance))
        sign = 0.0 if e.kind == "spring" else (1.0 if e.action == "push" else -1.0)
        return {"elem": e, "ends": ends, "sign": sign}

    @classmethod
    def load(cls, path: str | os.PathLike | None = None,
             xacro_args: dict[str, str] | None = None) -> PaperModel:
        return cls(load_description(bundled_urdf() if path is None else path, xacro_args))

    # ------------------------------------------------------------------ interface
    def _fast(self, x, p, jac):
        """``_evaluate`` at real x (33) and p, or None where it does not apply: complex input (a
        caller's complex step), wrong shapes, or a state where an expression is not finite (a
        zero-length element, inf/nan input), left to the transcription, which handles them as
        it always has."""
        x, p = np.asarray(x), np.asarray(p)
        if (x.shape != (self.nx,) or p.shape != (self.defaults.size,)
                or x.dtype.kind not in "fiu" or p.dtype.kind not in "fiu"):
            return None
        try:
            F, Jx, Jp = self._evaluate(x.tolist(), p.tolist(), jac)
        except (ArithmeticError, ValueError):          # math's ZeroDivisionError, domain errors
            return None
        s = sum(F)
        if s - s != 0.0:                 # nan or inf somewhere (or an overflowing sum: harmless)
            return None
        return np.array(F), Jx, Jp

    #: the paper's formulation is written for the file's geometry (``_build_variant`` refuses others)
    varies_geometry = False

    def differentiating(self, names):
        geo = [n for n in names if n in self.geometric_parameters]
        if geo:
            self._build_variant({n: math.nan for n in geo})
        return self

    def _build_variant(self, values):
        changed = [n for n, v in values.items() if v != self.root_description.parameters[n].value]
        raise ParameterError(f"the paper model is written for the file's geometry: geometric parameter "
                             f"{', '.join(repr(n) for n in changed)} needs the exact model (mlg_pin.Gear)")

    def residual(self, x, p):
        """F(x; p): eq. 5 (19 rows, m and rad) then eq. 14 (14 rows, N and N*m)."""
        if self._geo_idx.size:
            self.at(p)                   # another geometry: refused (``_build_variant``)
        out = self._fast(x, p, False)
        if out is not None:
            return out[0]
        checks.lengths(self, x, p, "the paper's equations")     # (off the hot path: _fast declined)
        x = np.asarray(x)
        F = np.concatenate([self.geometric_residual(x[:N_GEOMETRY]), self.force_residual(x, p)])
        if not np.all(np.isfinite(F)):
            bad = checks.not_finite(x, p, self.param_names)
            raise AssemblyError("the paper's equations are not finite at this state"
                                + (f" ({bad} is not finite)" if bad else ""))
        return F

    def jacobian(self, x, p):
        """(dF/dx, dF/dp), analytic (``_evaluate``; equal to the complex step of the transcription to
        rounding).  The equations are analytic except at theta1 = 0, where the unsigned eta of
        eq. 3 has a corner: there the theta1 -> 0+ one-sided derivative is returned, as the
        complex step gives it."""
        if self._geo_idx.size:
            self.at(p)
        out = self._fast(x, p, True)
        if out is not None:
            return out[1], out[2]
        checks.lengths(self, x, p, "the paper's equations")
        return self._jacobian_complex_step(x, p)

    def _jacobian_complex_step(self, x, p):
        """(dF/dx, dF/dp) by complex step through the transcription (``geometric_residual``,
        ``force_residual``): exact to rounding, the reference the analytic Jacobian is tested on."""
        x = np.asarray(x, float)
        p = np.asarray(p, float)
        n, npar = x.size, p.size
        # all n + npar perturbed copies at once (columns of a batch)
        X = np.repeat(x[:, None], n + npar, axis=1).astype(complex)
        Pm = np.repeat(p[:, None], n + npar, axis=1).astype(complex)
        X[np.arange(n), np.arange(n)] += 1j * _COMPLEX_STEP
        Pm[np.arange(npar), n + np.arange(npar)] += 1j * _COMPLEX_STEP
        J = self._residual_c(X, Pm).imag / _COMPLEX_STEP
        return J[:, :n], J[:, n:]

    def _residual_c(self, x, p):
        return np.concatenate([self.geometric_residual(x[:N_GEOMETRY]), self.force_residual(x, p)])

    def residual_and_jacobian(self, x, p):
        """(F, dF/dx, dF/dp) from one evaluation."""
        if self._geo_idx.size:
            self.at(p)
        out = self._fast(x, p, True)
        if out is not None:
            return out
        checks.lengths(self, x, p, "the paper's equations")
        Jx, Jp = self._jacobian_complex_step(x, p)
        return self.residual(x, p), Jx, Jp

    def overcentre_angle(self, x) -> float:
        """theta_ov (rad), wrapped to (-pi, pi]: the paper's theta4 - theta5 times ``ov_sign``, so that
        it is measured about the lock knee's axis like ``Gear.overcentre_angle`` (positive above)."""
        try:
            d = self.ov_sign * float(np.real(x[THETA_INDEX[4]] - x[THETA_INDEX[5]]))
        except (IndexError, TypeError, ValueError):
            raise InputError(f"overcentre_angle: x must be a configuration or a state (at least {N_GEOMETRY} "
                             f"numbers)") from None
        if not math.isfinite(d):
            raise InputError("overcentre_angle: x holds a non-finite angle")
        return math.atan2(math.sin(d), math.cos(d))

    def overcentre_gradient(self) -> np.ndarray:
        """d theta_ov / d(geometry) (constant)."""
        g = np.zeros(N_GEOMETRY)
        g[THETA_INDEX[4]], g[THETA_INDEX[5]] = self.ov_sign, -self.ov_sign
        return g

    def retraction_angle(self, x) -> float:
        """theta1 (rad), positive retracting."""
        try:
            v = float(np.real(x[3]))
        except (IndexError, TypeError, ValueError):
            raise InputError(f"retraction_angle: x must be a configuration or a state (at least {N_GEOMETRY} "
                             f"numbers)") from None
        if not math.isfinite(v):
            raise InputError(f"retraction_angle: x[3] = {v} is not finite")
        return v

    def retraction_gradient(self) -> np.ndarray:
        """d theta1 / d(geometry) (constant)."""
        g = np.zeros(N_GEOMETRY)
        g[3] = 1.0
        return g

    def stop_column(self, x) -> np.ndarray:
        """dF/dr of the over-centre stop's reaction r (positive pushing theta_ov up): a pair of
        moments about the local x axis between the lock links, ov_sign * r on link 4 and -ov_sign * r
        on link 5 (virtual work r d theta_ov = r ov_sign (d theta4 - d theta5)); each enters its
        link's moment balance (eq. 6) as an applied moment."""
        s = np.zeros(self.nx)
        s[self._LINK4_MOMENT] = self.ov_sign
        s[self._LINK5_MOMENT] = -self.ov_sign
        return s

    def state_scale(self) -> np.ndarray:
        """Typical magnitudes of the state components (m, rad, N)."""
        weight = sum(self.masses.values()) * float(np.linalg.norm(self.gravity))
        return np.concatenate([np.ones(N_GEOMETRY), np.full(N_FORCE, max(weight, 1.0))])

    # ------------------------------------------------------------------ assembly (geometry only)
    def _geometry_from_angles(self, th):
        """The 20 geometric unknowns from (theta1..theta5): CGs by eq. 5 rows 1-6, 8-9, 13-14, 16-17."""
        th1, t2, t3, t4, t5 = th
        Al, _, _, _ = self.local_points(th1)
        A = Al[1:]
        c2 = A + self.l2 / 2 * in_plane_direction(t2)
        c3 = c2 + self.l2 / 2 * in_plane_direction(t2) + self.l3 / 2 * in_plane_direction(t3)
        P = c2 + self.l24 * in_plane_direction(self.beta24 + t2)
        c4 = P - self.l4 / 2 * in_plane_direction(t4)
        c5 = c4 - self.l4 / 2 * in_plane_direction(t4) - self.l5 / 2 * in_plane_direction(t5)
        z = 0.0 * th1
        return np.array([z - self.C, self.l1 * np.sin(th1), self.l1 * np.cos(th1), th1,
                         z, c2[0], c2[1], t2, z, c3[0], c3[1], t3,
                         z, c4[0], c4[1], t4, z, c5[0], c5[1], t5])

    def _loop_residual(self, th, theta_ov):
        """Reduced closure: B (2 rows), H (2 rows), theta4 - theta5 - theta_ov (1 row)."""
        g = self._geometry_from_angles(th)
        r = self.geometric_residual(g)
        return np.array([r[9], r[10], r[17], r[18], self.ov_sign * (th[3] - th[4]) - theta_ov])

    def _geometry_from_angles_fast(self, th):
        """``_geometry_from_angles`` on Python floats (same expressions, same order): a list."""
        th1, t2, t3, t4, t5 = th
        Aly, Alz = self._frame_at(th1)[9]
        h2, h3, h4, h5, l24 = self.l2 / 2, self.l3 / 2, self.l4 / 2, self.l5 / 2, self.l24
        e2 = (math.cos(t2), math.sin(t2))
        eb = (math.cos(self.beta24 + t2), math.sin(self.beta24 + t2))
        e3, e4, e5 = (math.cos(t3), math.sin(t3)), (math.cos(t4), math.sin(t4)), (math.cos(t5), math.sin(t5))
        c2 = [Aly + h2 * e2[0], Alz + h2 * e2[1]]
        c3 = [c2[k] + h2 * e2[k] + h3 * e3[k] for k in (0, 1)]
        P = [c2[k] + l24 * eb[k] for k in (0, 1)]
        c4 = [P[k] - h4 * e4[k] for k in (0, 1)]
        c5 = [c4[k] - h4 * e4[k] - h5 * e5[k] for k in (0, 1)]
        return [-self.C, self.l1 * math.sin(th1), self.l1 * math.cos(th1), th1,
                0.0, c2[0], c2[1], t2, 0.0, c3[0], c3[1], t3,
                0.0, c4[0], c4[1], t4, 0.0, c5[0], c5[1], t5]

    def _closure(self, th, theta_ov):
        """``_loop_residual`` (5 rows: B, H, theta_ov) at real angles and its 5x5 Jacobian in
        (theta1..theta5), analytic: with the CGs of ``_geometry_from_angles`` the ends of the
        chains are B = A + l2 e2 + l3 e3 and H = A + l2/2 e2 + l24 e(beta24 + theta2) - l4 e4 - l5 e5
        (local), e' = e-perp; A, B_l, H_l turn with theta1 (``_frame_at``; A's local y does not:
        row 1 of T_g-l is that of T')."""
        th1, t2, t3, t4, t5 = th
        fr = self._frame_at(th1)
        (Bly, Blz), (dBly, dBlz), (Hly, Hlz), (dHly, dHlz) = fr[11], fr[12], fr[13], fr[14]
        dAlz = fr[10][1]
        g = self._geometry_from_angles_fast(th)
        h2, h3, h4, h5, l24 = self.l2 / 2, self.l3 / 2, self.l4 / 2, self.l5 / 2, self.l24
        ct2, st2, ct3, st3 = math.cos(t2), math.sin(t2), math.cos(t3), math.sin(t3)
        ct4, st4, ct5, st5 = math.cos(t4), math.sin(t4), math.cos(t5), math.sin(t5)
        cb, sb = math.cos(self.beta24 + t2), math.sin(self.beta24 + t2)
        sg = self.ov_sign
        # eq. 5 rows 10-11 and 18-19 as geometric_residual writes them
        r = [g[9] + h3 * ct3 - Bly, g[10] + h3 * st3 - Blz,
             g[17] - h5 * ct5 - Hly, g[18] - h5 * st5 - Hlz,
             sg * (t4 - t5) - theta_ov]
        J = [[-dBly, -2 * h2 * st2, -2 * h3 * st3, 0.0, 0.0],
             [dAlz - dBlz, 2 * h2 * ct2, 2 * h3 * ct3, 0.0, 0.0],
             [-dHly, -h2 * st2 - l24 * sb, 0.0, 2 * h4 * st4, 2 * h5 * st5],
             [dAlz - dHlz, h2 * ct2 + l24 * cb, 0.0, -2 * h4 * ct4, -2 * h5 * ct5],
             [0.0, 0.0, 0.0, sg, -sg]]
        return r, J

    def _newton_angles(self, th, theta_ov, tol, max_iter):
        # the angles stay Python floats between the 5x5 solves (the same IEEE operations as on
        # arrays, without numpy's per-call cost on 5-vectors)
        th = [float(v) for v in th]
        err = float("inf")
        for _ in range(max_iter):
            try:
                r, J = self._closure(th, theta_ov)
            except (ArithmeticError, ValueError):   # where numpy gave nan (e.g. n0 . n = 0 in eq. 3)
                break
            err = math.sqrt(sum(v * v for v in r))
            if err < tol:
                return np.array(th)
            try:
                d = np.linalg.solve(J, [-v for v in r]).tolist()
            except np.linalg.LinAlgError:
                break
            s = max(abs(v) for v in d)
            if s > 0.2:                      # a step of more than ~0.2 rad has left the local model
                d = [v * (0.2 / s) for v in d]
            th = [a + b for a, b in zip(th, d)]
            if not all(map(math.isfinite, th)):
                break
        raise AssemblyError(f"the paper's loops do not close at theta_ov = {math.degrees(theta_ov):.3f} deg: "
                            f"closure error {err:.3g} after {max_iter} Newton steps")

    def _start_angles(self, sign):
        """A first configuration at theta1 = 0: side-stay along A -> B, lock links by the triangle
        P-E-H on the requested side (sign of theta_ov).  A constant of the geometry: memoised
        (every assemble without a seed starts here)."""
        memo = self._start_memo
        if sign not in memo:
            memo[sign] = self._start_angles_uncached(sign)
        th, ov = memo[sign]
        return th.copy(), ov

    def _start_angles_uncached(self, sign):
        Al, Bl, Hl, _ = self.local_points(0.0)
        A, B, H = Al[1:], Bl[1:], Hl[1:]
        d = B - A
        t2 = t3 = math.atan2(d[1], d[0])
        c2 = A + self.l2 / 2 * in_plane_direction(t2)
        P = c2 + self.l24 * in_plane_direction(self.beta24 + t2)
        w = H - P
        L = float(np.hypot(*w))
        if L >= self.l4 + self.l5:
            raise AssemblyError("the lock links cannot reach H from P in the paper's geometry")
        # E at l5 from H and l4 from P; two solutions, mirror images about the line HP
        a = (self.l5 ** 2 - self.l4 ** 2 + L ** 2) / (2 * L)
        h = math.sqrt(max(self.l5 ** 2 - a ** 2, 0.0))
        u = (P - H) / L
        for side in (1.0, -1.0):
            E = H + a * u + side * h * in_plane_normal(math.atan2(u[1], u[0]))
            t5 = math.atan2(*(E - H)[::-1])
            t4 = math.atan2(*(P - E)[::-1])
            ov = self.ov_sign * math.atan2(math.sin(t4 - t5), math.cos(t4 - t5))
            if ov * sign > 0:
                return np.array([0.0, t2, t3, t4, t5]), ov
        raise AssemblyError("no lock-link assembly on the requested side")

    def _angles(self, g):
        return np.array([g[THETA_INDEX[i]] for i in range(1, 6)], float)

    def assemble(self, theta_ov: float | None = None, seed=None, tol: float = 1e-13,
                 max_iter: int = 60) -> np.ndarray:
        """The 20 geometric unknowns closing eq. 5 at a prescribed theta_ov (rad): Newton on the
        reduced loop equations, walking theta_ov in steps of at most 5 deg from the seed (or from
        the straight side-stay at theta1 = 0 on the requested side)."""
        if theta_ov is None:
            raise InputError("assemble needs theta_ov")
        theta_ov = checks.number(theta_ov, "assemble: theta_ov (rad)")
        seed = checks.seed(self, seed, "assemble: seed")
        tol = checks.positive(tol, "assemble: tol")
        max_iter = checks.count(max_iter, "assemble: max_iter")
        if seed is not None:
            th = self._angles(seed)
            start = self.ov_sign * float(th[3] - th[4])
        else:
            th, start = self._start_angles(1.0 if theta_ov >= 0 else -1.0)
        n = max(1, math.ceil(abs(theta_ov - start) / math.radians(5.0)))
        # Each sub-step starts Newton from the last one: its first step is the tangent predictor.
        # (A secant predictor and looser intermediate closures would save ~25% of a cold walk but
        # change the Newton path, hence the result within tol: up to 1e-12 of the angles where the
        # loops are ill-conditioned, theta_ov ~ +-120-155 deg.  Kept to the path of the reference.)
        for i in range(1, n + 1):
            th = self._newton_angles(th, start + (theta_ov - start) * i / n, tol, max_iter)
        g = self._geometry_from_angles_fast(th.tolist())
        r = self._evaluate(g, None, False)[0]
        if math.sqrt(sum(v * v for v in r)) > 1e-9:
            raise AssemblyError(f"eq. 5 is not closed at theta_ov = {math.degrees(theta_ov):.3f} deg")
        return np.array(g)
