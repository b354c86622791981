"""The paper's equations as it writes them (Yin et al., J. Aircraft 54(6), 2017, eqs. 1-14 and
appendix): the transcription that ``mlg_pin.model.paper_model.PaperModel`` is built on.

Eqs. 1-4 (the local frame T_g-l and the strut points), eq. 5 (the 19 geometric constraints) and
eqs. 6-14 (the 14 balances), written with numpy on arrays that may carry a trailing batch axis and
complex entries, so that a complex step differentiates them exactly (``PaperModel.
_jacobian_complex_step``: the reference for the hand-written derivatives of ``paper_fast``).
OCR fixes are commented where they are used (see the docstring of ``paper_model``).
"""
from __future__ import annotations

import math

import numpy as np

from .frames import cross

GEOMETRY_NAMES = ("X1", "Y1", "Z1", "theta1", "x2", "y2", "z2", "theta2", "x3", "y3", "z3", "theta3",
                  "x4", "y4", "z4", "theta4", "x5", "y5", "z5", "theta5")
FORCE_NAMES = ("F2RA_x", "F24_y", "F24_z", "F23_y", "F23_z", "F31_x", "F31_y", "F31_z",
               "F45_y", "F45_z", "F51_x", "F51_y", "F51_z")
#: the state's sizes: the 20 coordinates of eq. 5 (x[:N_GEOMETRY]), then the 13 internal forces
N_GEOMETRY, N_FORCE = len(GEOMETRY_NAMES), len(FORCE_NAMES)
#: index in x of each body's angle theta_i (i = 1..5: the strut, then the four links)
THETA_INDEX = {1: 3, 2: 7, 3: 11, 4: 15, 5: 19}


def in_plane_direction(th):
    """e(theta): the unit vector at angle ``th`` in a link's (local y, z) plane, the paper's
    (cos theta, sin theta) along which a link of that angle lies."""
    return np.array([np.cos(th), np.sin(th)])


def in_plane_normal(th):
    """e(theta) turned by +90 deg about the local x axis: (-sin theta, cos theta)."""
    return np.array([-np.sin(th), np.cos(th)])


def _mv(M, v):
    """Matrix times vector, either of them possibly carrying a trailing batch axis (the
    complex-step Jacobian evaluates all its columns in one call)."""
    return np.einsum("ij...,j...->i...", M, v)


def _mm(M, N):
    return np.einsum("ik...,kj...->ij...", M, N)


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


class PaperEquations:
    """Mixin of ``PaperModel``: the paper's equations on the geometry the model was built with
    (``self.A``, ``self.B0``, ``self.H0``, the lengths, ``self.T_prime``, the masses, the elements)."""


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
        n0 = cross(self.A, self.B0)
        n = cross(self.A, B)
        c = cross(n0, n)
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
        e2, e3, e4, e5 = (in_plane_direction(t) for t in (t2, t3, t4, t5))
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
            *(c4 + l4 / 2 * e4 - (c2 + l24 * in_plane_direction(b24 + t2))),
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
                th = g[THETA_INDEX[i]]
                pts.append((i, c + a * in_plane_direction(th) + b * in_plane_normal(th)))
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
        g, f = x[:N_GEOMETRY], x[N_GEOMETRY:]
        vals = self._values(p)
        th1 = g[3]
        _, Bl, _, T = self.local_points(th1)
        gl = _mv(T, self.gravity)                   # gravity in the local frame
        gx, gyz = gl[0], gl[1:]
        m = self.masses
        l2, l3, l4, l5 = self.l2, self.l3, self.l4, self.l5
        c = {i: np.array([g[4 * (i - 1) + 1], g[4 * (i - 1) + 2]]) for i in range(2, 6)}
        t = {i: g[THETA_INDEX[i]] for i in range(2, 6)}
        F2RAx, F24, F23 = f[0], f[1:3], f[3:5]
        F31x, F31 = f[5], f[6:8]
        F45 = f[8:10]
        F51x, F51 = f[10], f[11:13]
        A = c[2] - l2 / 2 * in_plane_direction(t[2])
        K = c[2] + l2 / 2 * in_plane_direction(t[2])
        P = c[2] + self.l24 * in_plane_direction(self.beta24 + t[2])
        E = c[4] - l4 / 2 * in_plane_direction(t[4])
        B = c[3] + l3 / 2 * in_plane_direction(t[3])
        H = c[5] - l5 / 2 * in_plane_direction(t[5])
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
