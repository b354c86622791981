"""The paper's equations again, fast: the same expressions as ``paper_equations`` on Python floats,
in the same order, with their derivatives written by hand (``PaperModel.residual``/``jacobian``).

The analyses evaluate F, dF/dx and dF/dp some 10^4 times, where numpy's per-call cost on 2- and
3-vectors dominates the transcription; tests/test_paper_speed.py checks this writing against the
complex step of the transcription and against central differences.
"""
from __future__ import annotations

import math
from array import array

import numpy as np

from .frames import cross
from .paper_equations import N_GEOMETRY


class PaperFastEvaluation:
    """Mixin of ``PaperModel``: ``_evaluate`` (F with dF/dx, dF/dp) and ``_frame_at`` (eqs. 1-4 with
    their theta1-derivatives, memoised on the last theta1)."""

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
        self._fn0 = tup(cross(self.A, self.B0))             # eq. 3's normal of OAB at theta1 = 0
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
        X1, Y1, Z1, th1, x2, y2, z2, t2, x3, y3, z3, t3, x4, y4, z4, t4, x5, y5, z5, t5 = x[:N_GEOMETRY]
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
        F2RAx, F24y, F24z, F23y, F23z, F31x, F31y, F31z, F45y, F45z, F51x, F51y, F51z = x[N_GEOMETRY:]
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
