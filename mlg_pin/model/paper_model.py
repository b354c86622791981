"""The paper's own formulation (Yin et al., J. Aircraft 54(6), 2017, eqs. 1-14 and appendix),
transcribed as a reference model with the same interface as ``mlg_pin.gear.Gear``.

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

Two writings of the same equations: ``geometric_residual`` and ``force_residual`` are the
transcription (numpy, differentiable by complex step: ``_jacobian_complex_step``); ``residual``,
``jacobian`` and ``assemble`` use ``_evaluate``, ``_frame_at`` and ``_closure``, the same
expressions on Python floats with analytic derivatives, ~8x cheaper, equal to rounding
(tests/test_paper_speed.py).  Complex or non-finite input goes to the transcription.
"""
from __future__ import annotations

import math
import os
from array import array

import numpy as np

from ..errors import AssemblyError, GearFileError
from .description import GearDescription, load_description
from .protocol import NamedParameters

GEOMETRY_NAMES = ("X1", "Y1", "Z1", "theta1", "x2", "y2", "z2", "theta2", "x3", "y3", "z3", "theta3",
                  "x4", "y4", "z4", "theta4", "x5", "y5", "z5", "theta5")
FORCE_NAMES = ("F2RA_x", "F24_y", "F24_z", "F23_y", "F23_z", "F31_x", "F31_y", "F31_z",
               "F45_y", "F45_z", "F51_x", "F51_y", "F51_z")
_NG, _NF = len(GEOMETRY_NAMES), len(FORCE_NAMES)
_TH = {1: 3, 2: 7, 3: 11, 4: 15, 5: 19}          # index of theta_i in x
_CG = {i: slice(4 * (i - 1), 4 * (i - 1) + 3) for i in range(1, 6)}
_CS_H = 1e-30                                    # complex-step size (no cancellation error)


def _e(th):
    return np.array([np.cos(th), np.sin(th)])


def _eperp(th):
    # e rotated by +90 deg about the local x axis
    return np.array([-np.sin(th), np.cos(th)])


def _mv(M, v):
    """Matrix times vector, either of them possibly carrying a trailing batch axis (the
    complex-step Jacobian evaluates all its columns in one call)."""
    return np.einsum("ij...,j...->i...", M, v)


def _mm(M, N):
    return np.einsum("ik...,kj...->ij...", M, N)


def _cross3(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a, b):
    return np.einsum("i...,i...->...", a, b)


def _cross2(r, f):
    """Moment about the local +x axis of an in-plane force f at arm r: r_y f_z - r_z f_y."""
    return r[0] * f[1] - r[1] * f[0]


def euler_xyz(alpha, beta, gamma) -> np.ndarray:
    """Eq. 1: T'_g-l for the X-Y'-Z'' (Cardan) rotations alpha, beta, gamma.  The paper applies it
    as local = T'_g-l . global (below eq. 5), i.e. its rows are the local axes in global
    coordinates; only this reading gives |AB| = 1.90033 m in the (y, z) plane (MODEL-NOTES)."""
    ca, sa, cb, sb, cg, sg = (math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta),
                              math.cos(gamma), math.sin(gamma))
    return np.array([
        [cb * cg, -cb * sg, sb],
        [sa * sb * cg + ca * sg, -sa * sb * sg + ca * cg, -sa * cb],
        [-ca * sb * cg + sa * sg, ca * sb * sg + sa * cg, ca * cb],
    ])


class PaperModel(NamedParameters):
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
        self.nq = _NG
        self.nx = _NG + _NF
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
    def load(cls, path: str | os.PathLike | None = None) -> PaperModel:
        from .exact import bundled_urdf
        return cls(load_description(bundled_urdf() if path is None else path))

    # ------------------------------------------------------------------ parameters (as Gear)

    # ------------------------------------------------------------------ eqs. 1-4: the local frame
    def strut_points(self, theta1):
        """B(theta1), H(theta1) in global coordinates: points on the strut turn with it about -X."""
        c, s = np.cos(theta1), np.sin(theta1)
        z = 0.0 * s
        R = np.array([[1.0 + z, z, z], [z, c, s], [z, -s, c]])
        return _mv(R, self.B0), _mv(R, self.H0)

    def eta(self, theta1):
        """Eq. 3: the angle between the normals of plane OAB at 0 and at theta1, UNSIGNED.
        Computed as atan(|n0 x n|/(n0 . n)): the same number as the paper's arccos of the
        normalised dot product, without arccos' loss of precision near 1 (eta ~ 1e-4 rad here).
        Not smooth at theta1 = 0, where eta has a |theta1| corner: that is the paper's formulation."""
        B, _ = self.strut_points(theta1)
        n0 = _cross3(self.A, self.B0)
        n = _cross3(self.A, B)
        c = _cross3(n0, n)
        return np.arctan(np.sqrt(_dot(c, c)) / _dot(n0, n))

    def frame(self, theta1):
        """Eq. 4: T_g-l = T_theta1(eta) . T'_g-l (local = T_g-l . global), eq. 2 as printed."""
        et = self.eta(theta1)
        ce, se = np.cos(et), np.sin(et)
        z = 0.0 * ce
        T1 = np.array([[ce, z, se], [z, 1.0 + z, z], [-se, z, ce]])
        return _mm(T1, self.T_prime)

    def local_points(self, theta1):
        """(A, B, H) in the local frame (3-vectors; the paper uses only their y, z)."""
        T = self.frame(theta1)
        B, H = self.strut_points(theta1)
        return _mv(T, self.A), _mv(T, B), _mv(T, H), T

    # ------------------------------------------------------------------ eq. 5: geometry
    def geometric_residual(self, g):
        """The 19 constraints of eq. 5 (OCR typos fixed, see comments) at geometry g (20-vector)."""
        th1 = g[3]
        Al, Bl, Hl, _ = self.local_points(th1)
        A, B, H = Al[1:], Bl[1:], Hl[1:]
        X1, Y1, Z1 = g[0], g[1], g[2]
        y2, z2, t2 = g[5], g[6], g[7]
        y3, z3, t3 = g[9], g[10], g[11]
        y4, z4, t4 = g[13], g[14], g[15]
        y5, z5, t5 = g[17], g[18], g[19]
        l2, l3, l4, l5, l24, b24 = self.l2, self.l3, self.l4, self.l5, self.l24, self.beta24
        c2, c3, c4, c5 = (np.array([y2, z2]), np.array([y3, z3]), np.array([y4, z4]), np.array([y5, z5]))
        e2, e3, e4, e5 = _e(t2), _e(t3), _e(t4), _e(t5)
        r = [
            X1 + self.C,                                   # row 1
            Y1 - self.l1 * np.sin(th1),                    # row 2
            Z1 - self.l1 * np.cos(th1),                    # row 3
            g[4],                                          # row 4: x2 = 0 (every link in the plane)
            *(c2 - l2 / 2 * e2 - A),                       # rows 5-6: link 2 starts at A
            g[8],                                          # row 7: x3 = 0
            *(c2 + l2 / 2 * e2 - (c3 - l3 / 2 * e3)),      # rows 8-9: side-stay knee
            *(c3 + l3 / 2 * e3 - B),                       # rows 10-11: link 3 ends at B
            g[12],                                         # row 12: x4 = 0
            # rows 13-14: P.  OCR typos: row 13 starts with "x4" (it is y4) and both rows write
            # l24/2; the appendix C1, C2 use l24, the only reading that assembles (MODEL-NOTES).
            *(c4 + l4 / 2 * e4 - (c2 + l24 * _e(b24 + t2))),
            g[16],                                         # row 15: x5 = 0
            *(c5 + l5 / 2 * e5 - (c4 - l4 / 2 * e4)),      # rows 16-17: lock knee E
            # rows 18-19: link 5 ends at H.  OCR typo: row 19 reads "z3" (it is z5).
            *(c5 - l5 / 2 * e5 - H),
        ]
        return np.array(r)

    # ------------------------------------------------------------------ eqs. 6-14: balances
    def _element_forces(self, g, vals):
        """Spring (eq. 7) and unlock actuator (eq. 8) in the local plane: list of (link, point, force)."""
        out = []
        for el in self._elements:
            pts = []
            for i, ab0, dab, dref in el["ends"]:
                dist = dref.resolve(vals)
                a, b = ab0[0] + dist * dab[0], ab0[1] + dist * dab[1]
                c = np.array([g[4 * (i - 1) + 1], g[4 * (i - 1) + 2]])
                th = g[_TH[i]]
                pts.append((i, c + a * _e(th) + b * _eperp(th)))
            (i1, p1), (i2, p2) = pts
            d = p2 - p1
            L = np.sqrt(_dot(d, d))
            u = d / L                         # eq. 7/8: (low - up)/|...|: from end 1 towards end 2
            e = el["elem"]
            if e.kind == "spring":
                f1 = e.stiffness.resolve(vals) * (L - e.free_length.resolve(vals)) * u   # tension
            else:
                # eq. 8 as printed puts +F_u along (low - up) on link 2: a pull.  The URDF's action
                # attribute decides: push drives the ends apart.
                f1 = -el["sign"] * e.force.resolve(vals) * u
            out.append((i1, p1, f1))
            out.append((i2, p2, -f1))
        return out

    def force_residual(self, x, p):
        """The 14 balances of eq. 14, A F - B = 0, in the order of the appendix rows."""
        g, f = x[:_NG], x[_NG:]
        vals = self._values(p)
        th1 = g[3]
        _, Bl, _, T = self.local_points(th1)
        gl = _mv(T, self.gravity)                   # gravity in the local frame
        gx, gyz = gl[0], gl[1:]
        m = self.masses
        l2, l3, l4, l5 = self.l2, self.l3, self.l4, self.l5
        c = {i: np.array([g[4 * (i - 1) + 1], g[4 * (i - 1) + 2]]) for i in range(2, 6)}
        t = {i: g[_TH[i]] for i in range(2, 6)}
        F2RAx, F24, F23 = f[0], f[1:3], f[3:5]
        F31x, F31 = f[5], f[6:8]
        F45 = f[8:10]
        F51x, F51 = f[10], f[11:13]
        A = c[2] - l2 / 2 * _e(t[2])
        K = c[2] + l2 / 2 * _e(t[2])
        P = c[2] + self.l24 * _e(self.beta24 + t[2])
        E = c[4] - l4 / 2 * _e(t[4])
        B = c[3] + l3 / 2 * _e(t[3])
        H = c[5] - l5 / 2 * _e(t[5])
        # external in-plane loads per link: gravity at the CG, elements at their ends
        Fext = {i: m[i] * gyz for i in range(2, 6)}
        pivot = {2: A, 3: K, 4: P, 5: E}            # moment centres of the appendix rows
        Mext = {i: _cross2(c[i] - pivot[i], m[i] * gyz) for i in range(2, 6)}
        for i, pt, fo in self._element_forces(g, vals):
            Fext[i] = Fext[i] + fo
            Mext[i] = Mext[i] + _cross2(pt - pivot[i], fo)
        r = [
            # row 1: link 2, moment about A (coefficients C1, C2, -l2 s2, l2 c2, C3 of the appendix)
            _cross2(P - A, F24) + _cross2(K - A, F23) + Mext[2],
            # rows 2-4: link 3 (force F_{3;2} = -F23 at the knee, F31 at B), moment about the knee
            *(-F23 + F31 + Fext[3]),
            _cross2(B - K, F31) + Mext[3],
            # rows 5-7: link 4 (F_{4;2} = -F24 at P, F45 at E), moment about P
            *(-F24 + F45 + Fext[4]),
            _cross2(E - P, F45) + Mext[4],
            # rows 8-10: link 5 (F_{5;4} = -F45 at E, F51 at H), moment about E
            *(-F45 + F51 + Fext[5]),
            _cross2(H - E, F51) + Mext[5],
        ]
        # eq. 13, x direction (normal to the plane).  Appendix row 11 is OCR-shifted ("1 0 0 0 1 ...
        # 1"): the balance is F2RA_x + sum m_i g^x + F31_x + F51_x = 0 (eq. 13, second line).
        msum = sum(m[i] for i in range(2, 6))
        r.append(F2RAx + msum * gx + F31x + F51x)
        # eq. 13 first line: moments about the axis OB.  B and H (on OB) have no arm; signed arm of
        # an x-force at (y, z) about the unit vector u along OB: z u_y - y u_z.
        u = Bl[1:] / np.sqrt(_dot(Bl[1:], Bl[1:]))

        def arm_ob(q):
            return q[1] * u[0] - q[0] * u[1]
        r.append(F2RAx * arm_ob(A) + gx * sum(m[i] * arm_ob(c[i]) for i in range(2, 6)))
        # eq. 13 third line: moments about the local y axis (the paper's OA), arms = local z.
        # Written with the paper's local z (its "distance to OA"), as in the appendix C5, C6.
        r.append(F51x * H[1] + F31x * B[1] + gx * sum(m[i] * c[i][1] for i in range(2, 6)))
        # eq. 9 with eqs. 10-12: strut moment about +X.  F_{1;3} = t (-F_{3;1}), t = T^-1 = T^T
        # (T is a product of rotations).  Gravity term m1 g Y1 written for a general gravity vector.
        tmat = np.swapaxes(T, 0, 1)
        Bg, Hg = self.strut_points(th1)
        F13 = -_mv(tmat, np.array([F31x, F31[0], F31[1]]))
        F15 = -_mv(tmat, np.array([F51x, F51[0], F51[1]]))
        Y1, Z1 = g[1], g[2]
        grav = self.gravity
        r.append(-F13[1] * Bg[2] + F13[2] * Bg[1] - F15[1] * Hg[2] + F15[2] * Hg[1]
                 + m[1] * (Y1 * grav[2] - Z1 * grav[1]) - self._moment.resolve(vals))
        return np.array(r)

    # ------------------------------------------------------------------ the same equations, fast
    # ``geometric_residual`` and ``force_residual`` above are the transcription of the paper, kept
    # vectorised so that a complex step can differentiate them (``_jacobian_complex_step``).  The
    # analyses evaluate F, dF/dx and dF/dp some 10^4 times, where numpy's per-call cost on 2- and
    # 3-vectors dominates; ``_evaluate`` writes the same expressions on Python floats, in the same
    # order, with their derivatives by hand:
    #   - eqs. 1-4 (T_g-l, eta, B, H) depend on theta1 only: once per evaluation (``_frame_at``,
    #     memoised on the last theta1), with d/dtheta1;
    #   - eq. 5 is trigonometric in the angles and linear in the CGs;
    #   - eq. 14 is linear in the 13 forces (their columns are the coefficients) and in M_act.
    # tests/test_paper_speed.py checks them against the complex step of the transcription.

    def _prepare_evaluation(self):
        """Constants of ``_evaluate``: geometry as floats, parameter indices of the force elements,
        and the constant entries of the Jacobian."""
        def tup(v):
            return tuple(float(a) for a in v)

        self._fA, self._fB0, self._fH0 = tup(self.A), tup(self.B0), tup(self.H0)
        self._fn0 = tup(_cross3(self.A, self.B0))             # eq. 3's normal of OAB at theta1 = 0
        self._fTp = tuple(tup(row) for row in self.T_prime)
        self._fgrav = tup(self.gravity)
        # row 1 of T_g-l is that of T' (eq. 2 turns about the local y axis): A and gravity's local y
        self._fAly = sum(self.T_prime[1][j] * self._fA[j] for j in range(3))
        self._fgly = sum(self.T_prime[1][j] * self._fgrav[j] for j in range(3))
        self._frame_memo = None
        self._start_memo = {}

        def ref(r):
            # a ValueRef as (index into p or None, constant): resolve() without the name lookup
            if r is None:
                return None
            return (self._pidx[r.parameter], 0.0) if r.parameter is not None else (None, float(r.constant))

        # per element: (is spring, ends, then k and l_u refs for a spring, or the push/pull sign and
        # the force ref for the actuator); per end: (link, a0, b0, da, db, distance ref)
        self._fel = []
        for el in self._elements:
            e = el["elem"]
            ends = tuple((i, float(ab0[0]), float(ab0[1]), float(dab[0]), float(dab[1]), ref(dref))
                         for i, ab0, dab, dref in el["ends"])
            if e.kind == "spring":
                self._fel.append((True, ends, ref(e.stiffness), ref(e.free_length)))
            else:
                self._fel.append((False, ends, float(el["sign"]), ref(e.force)))
        self._fmoment = ref(self._moment)

        # entries of dF/dx and dF/dp that do not depend on the state
        J = np.zeros((self.nx, self.nx))
        ones = [(0, 0), (1, 1), (2, 2), (3, 4), (4, 5), (5, 6), (6, 8), (7, 5), (8, 6), (9, 9), (10, 10),
                (11, 12), (12, 13), (13, 14), (14, 16), (15, 17), (16, 18), (17, 17), (18, 18)]
        minus = [(7, 9), (8, 10), (12, 5), (13, 6), (15, 13), (16, 14)]
        # force balances of links 3-5 (rows 2-4, 5-7, 8-10 of eq. 14): -F_in + F_out
        ones += [(20, 26), (21, 27), (23, 28), (24, 29), (26, 31), (27, 32), (29, 20), (29, 25), (29, 30)]
        minus += [(20, 23), (21, 24), (23, 21), (24, 22), (26, 28), (27, 29)]
        for r, c in ones:
            J[r, c] = 1.0
        for r, c in minus:
            J[r, c] = -1.0
        g, m1 = self._fgrav, self.masses[1]
        J[32, 1], J[32, 2] = m1 * g[2], -m1 * g[1]        # eq. 9's gravity term m1 (Y1 g_z - Z1 g_y)
        Jp = np.zeros((self.nx, len(self.param_names)))
        if self._fmoment[0] is not None:
            Jp[32, self._fmoment[0]] = -1.0
        self._W = self.nx + len(self.param_names)
        self._rowoff = tuple(r * self._W for r in range(self.nx))
        self._Jt = array("d", np.hstack([J, Jp]).ravel().tolist())
        self._fmass = (0.0,) + tuple(float(self.masses[i]) for i in range(1, 6))   # by link number
        self._fmsum = sum(self.masses[i] for i in range(2, 6))     # as force_residual sums them

    def _frame_at(self, th1):
        """Eqs. 1-4 at one real theta1 (rad) with their theta1-derivatives: the rows of T_g-l and of
        dT_g-l/dtheta1, B and H in global coordinates, A, B, H and gravity in the local frame.

        eta is unsigned (eq. 3): d|n0 x n|/dtheta1 = (c . c')/|c| with c = n0 x n, which has a
        |theta1| corner at theta1 = 0 where c = 0.  There the theta1 -> 0+ slope |c'| is taken: the
        number the complex step of the transcription gives (sqrt of c.c = -h^2 |c'|^2 + 0i is
        +i h |c'|), so that both Jacobians agree at the down-lock's theta1 = 0 too.

        Memoised on the last theta1: the equations, their Jacobian and the assembly of one state
        ask for the same theta1 several times."""
        memo = self._frame_memo
        if memo is not None and memo[0] == th1:
            return memo[1]
        c, s = math.cos(th1), math.sin(th1)
        # strut_points: the strut turns about -X
        b0x, b0y, b0z = self._fB0
        h0x, h0y, h0z = self._fH0
        B = (b0x, c * b0y + s * b0z, -s * b0y + c * b0z)
        dB = (0.0, -s * b0y + c * b0z, -c * b0y - s * b0z)
        H = (h0x, c * h0y + s * h0z, -s * h0y + c * h0z)
        dH = (0.0, -s * h0y + c * h0z, -c * h0y - s * h0z)
        # eta (eq. 3), as atan(|n0 x n| / n0 . n) like ``eta``
        ax, ay, az = self._fA
        n0x, n0y, n0z = self._fn0
        nx_, ny_, nz_ = ay * B[2] - az * B[1], az * B[0] - ax * B[2], ax * B[1] - ay * B[0]
        dnx, dny, dnz = ay * dB[2] - az * dB[1], az * dB[0] - ax * dB[2], ax * dB[1] - ay * dB[0]
        cx, cy, cz = n0y * nz_ - n0z * ny_, n0z * nx_ - n0x * nz_, n0x * ny_ - n0y * nx_
        dcx, dcy, dcz = n0y * dnz - n0z * dny, n0z * dnx - n0x * dnz, n0x * dny - n0y * dnx
        sn = math.sqrt(cx * cx + cy * cy + cz * cz)
        dn = n0x * nx_ + n0y * ny_ + n0z * nz_
        eta = math.atan(sn / dn)
        dsn = (cx * dcx + cy * dcy + cz * dcz) / sn if sn > 0.0 else math.sqrt(dcx * dcx + dcy * dcy + dcz * dcz)
        ddn = n0x * dnx + n0y * dny + n0z * dnz
        deta = (dsn * dn - sn * ddn) / (dn * dn + sn * sn)
        # eq. 4: T = T_theta1(eta) T'; dT/dtheta1 = deta (row 2, 0, -row 0); row 1 is T''s
        ce, se = math.cos(eta), math.sin(eta)
        (p00, p01, p02), T1, (p20, p21, p22) = self._fTp
        T0 = (ce * p00 + se * p20, ce * p01 + se * p21, ce * p02 + se * p22)
        T2 = (-se * p00 + ce * p20, -se * p01 + ce * p21, -se * p02 + ce * p22)
        dT0 = (deta * T2[0], deta * T2[1], deta * T2[2])
        dT2 = (-deta * T0[0], -deta * T0[1], -deta * T0[2])
        t10, t11, t12 = T1
        gX, gY, gZ = self._fgrav
        T2A = T2[0] * ax + T2[1] * ay + T2[2] * az
        T2B = T2[0] * B[0] + T2[1] * B[1] + T2[2] * B[2]
        T2H = T2[0] * H[0] + T2[1] * H[1] + T2[2] * H[2]
        # T0 . v, for dT2 . v = -deta (T0 . v)
        T0B = T0[0] * B[0] + T0[1] * B[1] + T0[2] * B[2]
        T0H = T0[0] * H[0] + T0[1] * H[1] + T0[2] * H[2]
        T0A = T0[0] * ax + T0[1] * ay + T0[2] * az
        T0g = T0[0] * gX + T0[1] * gY + T0[2] * gZ
        T2g = T2[0] * gX + T2[1] * gY + T2[2] * gZ
        out = (T0, T1, T2, dT0, dT2, B, dB, H, dH,
               # A, B, H in the local frame (y, z) and their derivatives (row 1 of T is constant)
               (self._fAly, T2A), (0.0, -deta * T0A),
               (t10 * B[0] + t11 * B[1] + t12 * B[2], T2B),
               (t11 * dB[1] + t12 * dB[2], -deta * T0B + T2[1] * dB[1] + T2[2] * dB[2]),
               (t10 * H[0] + t11 * H[1] + t12 * H[2], T2H),
               (t11 * dH[1] + t12 * dH[2], -deta * T0H + T2[1] * dH[1] + T2[2] * dH[2]),
               # gravity in the local frame and its derivative
               (T0g, self._fgly, T2g), (deta * T2g, 0.0, -deta * T0g))
        self._frame_memo = (th1, out)
        return out

    def _evaluate(self, x, p, jac):
        """F(x; p) (list of 33 floats) and, with ``jac``, (dF/dx, dF/dp) as arrays: the expressions of
        ``geometric_residual`` and ``force_residual`` on Python floats (x, p: sequences of floats).
        With p None, x may be the geometry alone: eq. 5's 19 rows only."""
        X1, Y1, Z1, th1, x2, y2, z2, t2, x3, y3, z3, t3, x4, y4, z4, t4, x5, y5, z5, t5 = x[:_NG]
        (T0, T1, T2, dT0, dT2, Bg, dBg, Hg, dHg, (Aly, Alz), (dAly, dAlz), (Bly, Blz), (dBly, dBlz),
         (Hly, Hlz), (dHly, dHlz), (gx, gy, gz), (dgx, dgy, dgz)) = self._frame_at(th1)
        cos, sin = math.cos, math.sin
        l1, l24, b24 = self.l1, self.l24, self.beta24
        h2, h3, h4, h5 = self.l2 / 2, self.l3 / 2, self.l4 / 2, self.l5 / 2
        c1, s1 = cos(th1), sin(th1)
        ct2, st2, ct3, st3, ct4, st4, ct5, st5 = cos(t2), sin(t2), cos(t3), sin(t3), cos(t4), sin(t4), cos(t5), sin(t5)
        cb, sb = cos(b24 + t2), sin(b24 + t2)
        # ---- eq. 5 (rows as in geometric_residual)
        F = [X1 + self.C, Y1 - l1 * s1, Z1 - l1 * c1,
             x2, y2 - h2 * ct2 - Aly, z2 - h2 * st2 - Alz,
             x3, y2 + h2 * ct2 - (y3 - h3 * ct3), z2 + h2 * st2 - (z3 - h3 * st3),
             y3 + h3 * ct3 - Bly, z3 + h3 * st3 - Blz,
             x4, y4 + h4 * ct4 - (y2 + l24 * cb), z4 + h4 * st4 - (z2 + l24 * sb),
             x5, y5 + h5 * ct5 - (y4 - h4 * ct4), z5 + h5 * st5 - (z4 - h4 * st4),
             y5 - h5 * ct5 - Hly, z5 - h5 * st5 - Hlz]
        if p is None:
            return F, None, None
        F2RAx, F24y, F24z, F23y, F23z, F31x, F31y, F31z, F45y, F45z, F51x, F51y, F51z = x[_NG:]
        # ---- eq. 14 (rows as in force_residual); link ends, local (y, z)
        m = self._fmass
        Ay, Az = y2 - h2 * ct2, z2 - h2 * st2
        Ky, Kz = y2 + h2 * ct2, z2 + h2 * st2
        Py, Pz = y2 + l24 * cb, z2 + l24 * sb
        Ey, Ez = y4 - h4 * ct4, z4 - h4 * st4
        By, Bz = y3 + h3 * ct3, z3 + h3 * st3
        Hy, Hz = y5 - h5 * ct5, z5 - h5 * st5
        cy = (0.0, 0.0, y2, y3, y4, y5)
        cz = (0.0, 0.0, z2, z3, z4, z5)
        ct = (0.0, 0.0, ct2, ct3, ct4, ct5)
        st = (0.0, 0.0, st2, st3, st4, st5)
        # moment centres of the appendix rows: (y, z, link it is on, d/dt of that link)
        piv = (None, None, (Ay, Az, 2, h2 * st2, -h2 * ct2), (Ky, Kz, 2, -h2 * st2, h2 * ct2),
               (Py, Pz, 2, -l24 * sb, l24 * cb), (Ey, Ez, 4, h4 * st4, -h4 * ct4))
        # external loads: gravity at the CGs
        fey = [0.0, 0.0] + [m[i] * gy for i in range(2, 6)]
        fez = [0.0, 0.0] + [m[i] * gz for i in range(2, 6)]
        mex = [0.0, 0.0] + [(cy[i] - piv[i][0]) * fez[i] - (cz[i] - piv[i][1]) * fey[i] for i in range(2, 6)]
        # spring (eq. 7) and unlock actuator (eq. 8), as in _element_forces
        loads = []
        for spring, ends, r1, r2 in self._fel:
            pts = []
            for i, a0, b0, da, db, dref in ends:
                dist = dref[1] if dref[0] is None else p[dref[0]]
                a, b = a0 + dist * da, b0 + dist * db
                qy = cy[i] + a * ct[i] + b * -st[i]
                qz = cz[i] + a * st[i] + b * ct[i]
                pts.append((i, qy, qz, a, b, da, db, dref[0]))
            e1, e2 = pts
            dy, dz = e2[1] - e1[1], e2[2] - e1[2]
            L = math.sqrt(dy * dy + dz * dz)
            uy, uz = dy / L, dz / L
            if spring:
                k = r1[1] if r1[0] is None else p[r1[0]]
                L0 = r2[1] if r2[0] is None else p[r2[0]]
                mag = k * (L - L0)
            else:
                mag = -r1 * (r2[1] if r2[0] is None else p[r2[0]])
            f1y, f1z = mag * uy, mag * uz
            for (i, qy, qz, *_), fy, fz in ((e1, f1y, f1z), (e2, -f1y, -f1z)):
                fey[i] += fy
                fez[i] += fz
                mex[i] += (qy - piv[i][0]) * fz - (qz - piv[i][1]) * fy
            if jac:
                # G = df1/d(p2 - p1) (symmetric) and df1/dp_j for the element's own parameters
                if spring:
                    rho = (L - L0) / L
                    G = (k * (uy * uy + rho * (1.0 - uy * uy)), k * (1.0 - rho) * uy * uz,
                         k * (uz * uz + rho * (1.0 - uz * uz)))
                    dpar = [(r[0], dfy, dfz) for r, dfy, dfz in ((r1, (L - L0) * uy, (L - L0) * uz),
                                                                (r2, -k * uy, -k * uz)) if r[0] is not None]
                else:
                    q = mag / L
                    G = (q * (1.0 - uy * uy), -q * uy * uz, q * (1.0 - uz * uz))
                    dpar = [(r2[0], -r1 * uy, -r1 * uz)] if r2[0] is not None else []
                loads.append((e1, e2, f1y, f1z, G, dpar))
        u_ = math.sqrt(Bly * Bly + Blz * Blz)
        uy, uz = Bly / u_, Blz / u_                # unit vector along OB (eq. 13)
        S_ob = sum(m[i] * (cz[i] * uy - cy[i] * uz) for i in range(2, 6))
        S_z = sum(m[i] * cz[i] for i in range(2, 6))
        # eq. 9: F_{1;3} = -T^T F_{3;1}, F_{1;5} = -T^T F_{5;1}
        F13 = [-(T0[k] * F31x + T1[k] * F31y + T2[k] * F31z) for k in range(3)]
        F15 = [-(T0[k] * F51x + T1[k] * F51y + T2[k] * F51z) for k in range(3)]
        gg = self._fgrav
        Mref = self._fmoment
        F += [
            (Py - Ay) * F24z - (Pz - Az) * F24y + ((Ky - Ay) * F23z - (Kz - Az) * F23y) + mex[2],
            -F23y + F31y + fey[3], -F23z + F31z + fez[3],
            (By - Ky) * F31z - (Bz - Kz) * F31y + mex[3],
            -F24y + F45y + fey[4], -F24z + F45z + fez[4],
            (Ey - Py) * F45z - (Ez - Pz) * F45y + mex[4],
            -F45y + F51y + fey[5], -F45z + F51z + fez[5],
            (Hy - Ey) * F51z - (Hz - Ez) * F51y + mex[5],
            F2RAx + self._fmsum * gx + F31x + F51x,
            F2RAx * (Az * uy - Ay * uz) + gx * S_ob,
            F51x * Hz + F31x * Bz + gx * S_z,
            (-F13[1] * Bg[2] + F13[2] * Bg[1] - F15[1] * Hg[2] + F15[2] * Hg[1]
             + m[1] * (Y1 * gg[2] - Z1 * gg[1]) - (Mref[1] if Mref[0] is None else p[Mref[0]])),
        ]
        if not jac:
            return F, None, None

        # ---- dF/dx, dF/dp: one row-major (33, 33 + n_p) block, [dF/dx | dF/dp], accumulated in an
        # array.array (item updates at Python speed, ~270 of them) and handed to numpy without a copy
        W, NX = self._W, self.nx
        R = self._rowoff
        Jb = self._Jt[:]                            # the constant entries
        # eq. 5 (the CGs enter with +-1, in the template)
        Jb[R[1] + 3], Jb[R[2] + 3] = -l1 * c1, l1 * s1
        Jb[R[4] + 7], Jb[R[5] + 7], Jb[R[4] + 3], Jb[R[5] + 3] = h2 * st2, -h2 * ct2, -dAly, -dAlz
        Jb[R[7] + 7], Jb[R[8] + 7], Jb[R[7] + 11], Jb[R[8] + 11] = -h2 * st2, h2 * ct2, -h3 * st3, h3 * ct3
        Jb[R[9] + 11], Jb[R[10] + 11], Jb[R[9] + 3], Jb[R[10] + 3] = -h3 * st3, h3 * ct3, -dBly, -dBlz
        Jb[R[12] + 15], Jb[R[13] + 15], Jb[R[12] + 7], Jb[R[13] + 7] = -h4 * st4, h4 * ct4, l24 * sb, -l24 * cb
        Jb[R[15] + 19], Jb[R[16] + 19], Jb[R[15] + 15], Jb[R[16] + 15] = -h5 * st5, h5 * ct5, -h4 * st4, h4 * ct4
        Jb[R[17] + 19], Jb[R[18] + 19], Jb[R[17] + 3], Jb[R[18] + 3] = h5 * st5, -h5 * ct5, -dHly, -dHlz

        def on(ro, i, gy_, gz_, wy, wz):
            # row (offset ro) += (gy_, gz_) . dQ for a point Q on link i: dQ/d(y_i, z_i) = 1,
            # dQ/dtheta_i = (wy, wz)
            k = ro + 4 * i - 3
            Jb[k] += gy_
            Jb[k + 1] += gz_
            Jb[k + 2] += gy_ * wy + gz_ * wz

        # moment rows of eq. 6 written with the unknown forces: cross2(Q - O, F) for Q, O on links,
        # d/dF = (-(Q - O)_z, (Q - O)_y), d/dQ = (F_z, -F_y) = -d/dO
        wA, wK, wP = (h2 * st2, -h2 * ct2), (-h2 * st2, h2 * ct2), (-l24 * sb, l24 * cb)
        wE, wB, wH = (h4 * st4, -h4 * ct4), (-h3 * st3, h3 * ct3), (h5 * st5, -h5 * ct5)
        for row, Qy, Qz, iQ, wQ, Oy, Oz, iO, wO, cf, fy, fz in (
                (19, Py, Pz, 2, wP, Ay, Az, 2, wA, 21, F24y, F24z),
                (19, Ky, Kz, 2, wK, Ay, Az, 2, wA, 23, F23y, F23z),
                (22, By, Bz, 3, wB, Ky, Kz, 2, wK, 26, F31y, F31z),
                (25, Ey, Ez, 4, wE, Py, Pz, 2, wP, 28, F45y, F45z),
                (28, Hy, Hz, 5, wH, Ey, Ez, 4, wE, 31, F51y, F51z)):
            ro = R[row]
            Jb[ro + cf] += -(Qz - Oz)
            Jb[ro + cf + 1] += Qy - Oy
            on(ro, iQ, fz, -fy, *wQ)
            on(ro, iO, -fz, fy, *wO)
        frow = (None, None, None, R[20], R[23], R[26])   # y force balance of link i (z: next row)
        mrow = (None, None, R[19], R[22], R[25], R[28])  # moment balance of link i
        # gravity m_i g_local at the CG (depends on theta1 through T)
        for i in range(2, 6):
            fy, fz = m[i] * gy, m[i] * gz
            dfy, dfz = m[i] * dgy, m[i] * dgz
            if frow[i] is not None:
                Jb[frow[i] + 3] += dfy
                Jb[frow[i] + W + 3] += dfz
            Oy, Oz, iO, woy, woz = piv[i]
            ro = mrow[i]
            Jb[ro + 3] += (cy[i] - Oy) * dfz - (cz[i] - Oz) * dfy
            Jb[ro + 4 * i - 3] += fz
            Jb[ro + 4 * i - 2] -= fy
            on(ro, iO, -fz, fy, woy, woz)
        # force elements: f1 on end 1, -f1 on end 2; df1 = G d(p2 - p1) + sum_j df1/dp_j dp_j
        for e1, e2, f1y, f1z, (Gyy, Gyz, Gzz), dpar in loads:
            # each end: (link, point, d/dt of the point, d/d(distance parameter) of the point)
            ends = []
            for i, qy, qz, a, b, da, db, kd in (e1, e2):
                c_, s_ = ct[i], st[i]
                ends.append((i, qy, qz, -a * s_ - b * c_, a * c_ - b * s_, da * c_ - db * s_, da * s_ + db * c_,
                             None if kd is None else NX + kd))
            (j1, _, _, w1y, w1z, v1y, v1z, k1), (j2, _, _, w2y, w2z, v2y, v2z, k2) = ends
            for (i, qy, qz, wy, wz, vy, vz, kd), sg in ((ends[0], 1.0), (ends[1], -1.0)):
                fy, fz = sg * f1y, sg * f1z
                Oy, Oz, iO, woy, woz = piv[i]
                ro = mrow[i]
                rows = [(ro, -(qz - Oz), qy - Oy)]
                if frow[i] is not None:
                    rows += [(frow[i], 1.0, 0.0), (frow[i] + W, 0.0, 1.0)]
                # the moment arm moves with the point and with the moment centre
                on(ro, i, fz, -fy, wy, wz)
                on(ro, iO, -fz, fy, woy, woz)
                if kd is not None:
                    Jb[ro + kd] += fz * vy - fy * vz
                # the force moves with both ends and with the element's parameters
                for rr, ly, lz in rows:
                    hy, hz = sg * (Gyy * ly + Gyz * lz), sg * (Gyz * ly + Gzz * lz)
                    on(rr, j2, hy, hz, w2y, w2z)
                    on(rr, j1, -hy, -hz, w1y, w1z)
                    if k2 is not None:
                        Jb[rr + k2] += hy * v2y + hz * v2z
                    if k1 is not None:
                        Jb[rr + k1] -= hy * v1y + hz * v1z
                    for kp, dfy, dfz in dpar:
                        Jb[rr + NX + kp] += sg * (ly * dfy + lz * dfz)
        # eq. 13, x balance: gravity's x component
        Jb[R[29] + 3] += self._fmsum * dgx
        # eq. 13, moments about OB: arms z u_y - y u_z, u = B_l/|B_l| turns with theta1
        bd = uy * dBly + uz * dBlz
        duy, duz = (dBly - uy * bd) / u_, (dBlz - uz * bd) / u_
        r30, r31 = R[30], R[31]
        Jb[r30 + 20] = Az * uy - Ay * uz
        on(r30, 2, -F2RAx * uz, F2RAx * uy, *wA)
        for i in range(2, 6):
            Jb[r30 + 4 * i - 3] += -gx * m[i] * uz
            Jb[r30 + 4 * i - 2] += gx * m[i] * uy
            Jb[r31 + 4 * i - 2] += gx * m[i]
        Jb[r30 + 3] += (F2RAx * (Az * duy - Ay * duz) + dgx * S_ob
                        + gx * sum(m[i] * (cz[i] * duy - cy[i] * duz) for i in range(2, 6)))
        # eq. 13, moments about the local y axis: arms local z
        Jb[r31 + 30], Jb[r31 + 25] = Hz, Bz
        on(r31, 5, 0.0, F51x, *wH)
        on(r31, 3, 0.0, F31x, *wB)
        Jb[r31 + 3] += dgx * S_z
        # eq. 9: the strut moment, d/dF_{3;1}, d/dF_{5;1} and d/dtheta1 (T, B, H turn with theta1)
        r32 = R[32]
        for j, Tj in enumerate((T0, T1, T2)):
            Jb[r32 + 25 + j] = Tj[1] * Bg[2] - Tj[2] * Bg[1]
            Jb[r32 + 30 + j] = Tj[1] * Hg[2] - Tj[2] * Hg[1]
        dF13 = [-(dT0[k] * F31x + dT2[k] * F31z) for k in range(3)]
        dF15 = [-(dT0[k] * F51x + dT2[k] * F51z) for k in range(3)]
        Jb[r32 + 3] += (-dF13[1] * Bg[2] - F13[1] * dBg[2] + dF13[2] * Bg[1] + F13[2] * dBg[1]
                        - dF15[1] * Hg[2] - F15[1] * dHg[2] + dF15[2] * Hg[1] + F15[2] * dHg[1])
        M = np.frombuffer(Jb, dtype=float).reshape(NX, W)
        return F, M[:, :NX], M[:, NX:]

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

    def residual(self, x, p):
        """F(x; p): eq. 5 (19 rows, m and rad) then eq. 14 (14 rows, N and N*m)."""
        out = self._fast(x, p, False)
        if out is not None:
            return out[0]
        x = np.asarray(x)
        F = np.concatenate([self.geometric_residual(x[:_NG]), self.force_residual(x, p)])
        if not np.all(np.isfinite(F)):
            raise AssemblyError("the paper's equations are not finite at this state")
        return F

    def jacobian(self, x, p):
        """(dF/dx, dF/dp), analytic (``_evaluate``; equal to the complex step of the transcription to
        rounding).  The equations are analytic except at theta1 = 0, where the unsigned eta of
        eq. 3 has a corner: there the theta1 -> 0+ one-sided derivative is returned, as the
        complex step gives it."""
        out = self._fast(x, p, True)
        if out is not None:
            return out[1], out[2]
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
        X[np.arange(n), np.arange(n)] += 1j * _CS_H
        Pm[np.arange(npar), n + np.arange(npar)] += 1j * _CS_H
        J = self._residual_c(X, Pm).imag / _CS_H
        return J[:, :n], J[:, n:]

    def _residual_c(self, x, p):
        return np.concatenate([self.geometric_residual(x[:_NG]), self.force_residual(x, p)])

    def residual_and_jacobian(self, x, p):
        """(F, dF/dx, dF/dp) from one evaluation."""
        out = self._fast(x, p, True)
        if out is not None:
            return out
        Jx, Jp = self._jacobian_complex_step(x, p)
        return self.residual(x, p), Jx, Jp

    def overcentre_angle(self, x) -> float:
        """theta_ov (rad), wrapped to (-pi, pi]: the paper's theta4 - theta5 times ``ov_sign``, so that
        it is measured about the lock knee's axis like ``Gear.overcentre_angle`` (positive above)."""
        d = self.ov_sign * float(np.real(x[_TH[4]] - x[_TH[5]]))
        return math.atan2(math.sin(d), math.cos(d))

    def overcentre_gradient(self) -> np.ndarray:
        """d theta_ov / d(geometry) (constant)."""
        g = np.zeros(_NG)
        g[_TH[4]], g[_TH[5]] = self.ov_sign, -self.ov_sign
        return g

    def retraction_angle(self, x) -> float:
        """theta1 (rad), positive retracting."""
        return float(np.real(x[3]))

    def retraction_gradient(self) -> np.ndarray:
        """d theta1 / d(geometry) (constant)."""
        g = np.zeros(_NG)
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
        return np.concatenate([np.ones(_NG), np.full(_NF, max(weight, 1.0))])

    # ------------------------------------------------------------------ assembly (geometry only)
    def _geometry_from_angles(self, th):
        """The 20 geometric unknowns from (theta1..theta5): CGs by eq. 5 rows 1-6, 8-9, 13-14, 16-17."""
        th1, t2, t3, t4, t5 = th
        Al, _, _, _ = self.local_points(th1)
        A = Al[1:]
        c2 = A + self.l2 / 2 * _e(t2)
        c3 = c2 + self.l2 / 2 * _e(t2) + self.l3 / 2 * _e(t3)
        P = c2 + self.l24 * _e(self.beta24 + t2)
        c4 = P - self.l4 / 2 * _e(t4)
        c5 = c4 - self.l4 / 2 * _e(t4) - self.l5 / 2 * _e(t5)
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
        c2 = A + self.l2 / 2 * _e(t2)
        P = c2 + self.l24 * _e(self.beta24 + t2)
        w = H - P
        L = float(np.hypot(*w))
        if L >= self.l4 + self.l5:
            raise AssemblyError("the lock links cannot reach H from P in the paper's geometry")
        # E at l5 from H and l4 from P; two solutions, mirror images about the line HP
        a = (self.l5 ** 2 - self.l4 ** 2 + L ** 2) / (2 * L)
        h = math.sqrt(max(self.l5 ** 2 - a ** 2, 0.0))
        u = (P - H) / L
        for side in (1.0, -1.0):
            E = H + a * u + side * h * _eperp(math.atan2(u[1], u[0]))
            t5 = math.atan2(*(E - H)[::-1])
            t4 = math.atan2(*(P - E)[::-1])
            ov = self.ov_sign * math.atan2(math.sin(t4 - t5), math.cos(t4 - t5))
            if ov * sign > 0:
                return np.array([0.0, t2, t3, t4, t5]), ov
        raise AssemblyError("no lock-link assembly on the requested side")

    def _angles(self, g):
        return np.array([g[_TH[i]] for i in range(1, 6)], float)

    def assemble(self, theta_ov: float | None = None, seed=None, tol: float = 1e-13,
                 max_iter: int = 60) -> np.ndarray:
        """The 20 geometric unknowns closing eq. 5 at a prescribed theta_ov (rad): Newton on the
        reduced loop equations, walking theta_ov in steps of at most 5 deg from the seed (or from
        the straight side-stay at theta1 = 0 on the requested side)."""
        if theta_ov is None:
            raise ValueError("assemble needs theta_ov")
        theta_ov = float(theta_ov)
        if seed is not None:
            th = self._angles(np.asarray(seed)[:_NG])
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
