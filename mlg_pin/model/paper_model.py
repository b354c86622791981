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
"""
from __future__ import annotations

import math
import os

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
        return dict(elem=e, ends=ends, sign=sign)

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> "PaperModel":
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

    # ------------------------------------------------------------------ interface
    def residual(self, x, p):
        """F(x; p): eq. 5 (19 rows, m and rad) then eq. 14 (14 rows, N and N*m)."""
        x = np.asarray(x)
        F = np.concatenate([self.geometric_residual(x[:_NG]), self.force_residual(x, p)])
        if not np.all(np.isfinite(F)):
            raise AssemblyError("the paper's equations are not finite at this state")
        return F

    def jacobian(self, x, p):
        """(dF/dx, dF/dp) by complex step (exact to rounding; the equations are analytic except at
        theta1 = 0, where the unsigned eta of eq. 3 has a corner and the step gives the
        theta1 -> 0+ one-sided derivative)."""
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
        Jx, Jp = self.jacobian(x, p)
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

    def _newton_angles(self, th, theta_ov, tol, max_iter):
        th = np.array(th, float)
        err = float("inf")
        for _ in range(max_iter):
            r = self._loop_residual(th, theta_ov)
            err = float(np.linalg.norm(r))
            if err < tol:
                return th
            tc = np.repeat(th[:, None], 5, axis=1).astype(complex) + 1j * _CS_H * np.eye(5)
            J = self._loop_residual(tc, theta_ov).imag / _CS_H
            try:
                d = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError:
                break
            s = float(np.max(np.abs(d)))
            if s > 0.2:                      # a step of more than ~0.2 rad has left the local model
                d *= 0.2 / s
            th += d
            if not np.all(np.isfinite(th)):
                break
        raise AssemblyError(f"the paper's loops do not close at theta_ov = {math.degrees(theta_ov):.3f} deg: "
                            f"closure error {err:.3g} after {max_iter} Newton steps")

    def _start_angles(self, sign):
        """A first configuration at theta1 = 0: side-stay along A -> B, lock links by the triangle
        P-E-H on the requested side (sign of theta_ov)."""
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
        n = max(1, int(math.ceil(abs(theta_ov - start) / math.radians(5.0))))
        for i in range(1, n + 1):
            th = self._newton_angles(th, start + (theta_ov - start) * i / n, tol, max_iter)
        g = self._geometry_from_angles(th)
        if np.linalg.norm(self.geometric_residual(g)) > 1e-9:
            raise AssemblyError(f"eq. 5 is not closed at theta_ov = {math.degrees(theta_ov):.3f} deg")
        return g
