"""Exact geometric columns of dF/dp for the exact model: joint placements, loop points and masses.

A geometric parameter (``mlg_pin.model.geometry``) changes the mechanism, not a number in the
equations: it moves joint origins (and turns a placement to re-aim an axis), loop ends, element
ends and CGs, and changes masses.  Its column of dF/dp is exact here, in two steps:

1. The tangent of the geometry: the file's geometric elements applied in file order, as
   ``geometry.apply`` does, carrying along each number's derivative with respect to every
   geometric parameter at once (forward mode): a move is a unit translation, ``axis_through``
   the derivative of the smallest re-aiming rotation, a length the unit direction (half of it
   for a rod's CG), a turn axis x (point - centre), a mass its unit.  It depends on the geometry
   only: computed once per geometry and kept (``_tangent_cache``, keyed by the values).

2. The residual's derivative along that tangent, from the joint Jacobians of the same
   configuration.  A joint placement moved by the twist (dt, dw) (its parent link's frame) is a
   virtual joint just before it: every point it carries moves by v0 + w x P (world), the
   Jacobian columns (v_i; w_i) of the joints it carries are transported with it (w x v_i +
   v0 x w_i; w x w_i) and those of its ancestors are not.  A point moved in its link's frame
   moves alone (no column changes).  With J_P the position Jacobian of a point P and T_P its
   velocity, dJ_P = (transported columns) + w_i x T_P, and every term of F (gravity at each
   link's CG, the closure forces at the loop ends, the elements' forces at their ends, a planar
   loop's turning basis) is differentiated by the product rule.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import GearFileError
from .frames import cross, rpy_matrix
from .points import cross_matrix


def _unit_rotation(k: np.ndarray, angle: float) -> np.ndarray:
    K = cross_matrix(k)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b along the last axis, broadcast (``frames.cross`` on the transposes: np.cross costs
    ~100 us per call on these small stacks, most of an evaluation)."""
    return cross(a.T, b.T).T


def _vee(A: np.ndarray) -> np.ndarray:
    """The vector of the antisymmetric part of 3 x 3 matrices (..., 3, 3): [vee(A)]x = (A - A^T)/2."""
    return 0.5 * np.stack([A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0],
                           A[..., 1, 0] - A[..., 0, 1]], axis=-1)


class _Tangent:
    """The file's geometry at the model's values with its derivatives (``ng`` directions, one per
    geometric parameter): joint origins and rotations (the rotations' derivatives as angular
    vectors in the parent link's frame), loop ends, link masses and CGs."""

    def __init__(self, root, names: tuple[str, ...], values: dict[str, float]):
        self.desc, self.names = root, names
        ng = len(names)
        self.ng = ng
        file_values = root.parameter_values()
        new_values = {**file_values, **values}
        z = np.zeros((ng, 3))
        self.xyz = {n: j.xyz.astype(float).copy() for n, j in root.joints.items()}
        self.R = {n: rpy_matrix(j.rpy) for n, j in root.joints.items()}
        self.dxyz = {n: z.copy() for n in root.joints}
        self.dw = {n: z.copy() for n in root.joints}
        self.loop, self.dloop = {}, {}
        for lp in root.loops:
            for link, pl in ((lp.link1, lp.placement1), (lp.link2, lp.placement2)):
                self.loop[(lp.name, link)] = pl[0].astype(float).copy()
                self.dloop[(lp.name, link)] = z.copy()
        self.mass = {n: float(li.mass) for n, li in root.links.items()}
        self.dmass = {n: np.zeros(ng) for n in root.links}
        self.com = {n: li.com.astype(float).copy() for n, li in root.links.items()}
        self.dcom = {n: z.copy() for n in root.links}
        rods = {}

        def dref(r) -> np.ndarray:
            return np.array([1.0 if r.parameter == n else 0.0 for n in names])

        for ed in root.geometry:
            if ed.kind == "move":
                delta = np.array([r.resolve(new_values) - r.resolve(file_values) for r in ed.refs])
                ddelta = np.stack([dref(r) for r in ed.refs], axis=1)          # (ng, 3)
                if ed.joint is None:
                    key = (ed.loop, ed.link)
                    self.loop[key] = self.loop[key] + delta
                    self.dloop[key] = self.dloop[key] + ddelta
                    continue
                j = ed.joint
                t_new, dt_new = self.xyz[j] + delta, self.dxyz[j] + ddelta
                if ed.axis_through is not None:
                    self._aim_axis(j, ed.axis_through, t_new, dt_new)
                self.xyz[j], self.dxyz[j] = t_new, dt_new
            elif ed.kind == "length":
                L, dL = ed.refs[0].resolve(new_values), dref(ed.refs[0])
                v, dv = self._vector_to(ed.link, ed.to)
                nv = float(np.linalg.norm(v))
                u = v / nv
                dv_perp = (dv - np.outer(dv @ u, u)) / nv                       # d(v / |v|)
                v_new, dv_new = u * L, np.outer(dL, u) + L * dv_perp
                rods[ed.link] = (v_new, dv_new, ed.inertia)
                self._set_vector_to(ed.link, ed.to, v_new, dv_new)
            elif ed.kind == "mass":
                self.mass[ed.link] = ed.refs[0].resolve(new_values)
                self.dmass[ed.link] = dref(ed.refs[0])
            else:
                self._turn(ed, ed.refs[0].resolve(new_values) - ed.refs[0].resolve(file_values), dref(ed.refs[0]))
        for link, (v_new, dv_new, inertia) in rods.items():
            if inertia == "rod" and self.mass[link] > 0.0:
                self.com[link], self.dcom[link] = v_new / 2.0, dv_new / 2.0

    # --- the elements' derivatives
    def _axis(self, j: str) -> tuple[np.ndarray, np.ndarray]:
        """Joint j's axis in its parent's frame and its derivative (ng, 3)."""
        a = self.R[j] @ self.desc.joints[j].axis
        return a, np.cross(self.dw[j], a)

    def _aim_axis(self, j: str, through: str, t_new, dt_new) -> None:
        """j's placement turned by the smallest rotation R0 taking its axis a to the line through
        ``through``'s origin, b: R0 = I + [k]x + [k]x^2 / (1 + c), k = a x b, c = a . b (smooth
        through a = b, where geometry's Rodrigues form is the identity)."""
        a, da = self._axis(j)
        r, dr = t_new - self.xyz[through], dt_new - self.dxyz[through]
        nr = float(np.linalg.norm(r))
        if nr < 1e-9:
            raise GearFileError(f"the move puts '{j}' on '{through}': no axis through both")
        sign = 1.0 if a @ r >= 0 else -1.0
        b = sign * r / nr
        db = sign * (dr - np.outer(dr @ (r / nr), r / nr)) / nr
        k, c = np.cross(a, b), float(a @ b)
        dk, dc = np.cross(da, b) + np.cross(a, db), da @ b + db @ a
        K, dK = cross_matrix(k), cross_matrix(dk)
        R0 = np.eye(3) + K + K @ K / (1.0 + c)
        dR0 = dK + (dK @ K + K @ dK) / (1.0 + c) - (K @ K)[None] * (dc / (1.0 + c) ** 2)[:, None, None]
        # R_new = R0 R_j: dR_new R_new^T = dR0 R0^T + R0 [dw_j]x R0^T
        self.dw[j] = _vee(dR0 @ R0.T) + self.dw[j] @ R0.T
        self.R[j] = R0 @ self.R[j]

    def _vector_to(self, link: str, to: str):
        j = self.desc.joints.get(to)
        if j is not None and j.parent == link:
            return self.xyz[to], self.dxyz[to]
        return self.loop[(to, link)], self.dloop[(to, link)]

    def _set_vector_to(self, link: str, to: str, v, dv) -> None:
        j = self.desc.joints.get(to)
        if j is not None and j.parent == link:
            self.xyz[to], self.dxyz[to] = v, dv
        else:
            self.loop[(to, link)], self.dloop[(to, link)] = v, dv

    def _joints_down_to(self, link: str) -> list[str]:
        """The joints from the root link down to ``link``, in order."""
        if link == self.desc.root_link:
            return []
        jn = self.desc.parent_joint_of[link]
        return self._joints_down_to(self.desc.joints[jn].parent) + [jn]

    def _placement_zero(self, link: str):
        """(R, p) of a link's frame with every joint at 0, and their derivatives (the rotation's
        as angular vectors in the root's frame, (ng, 3) each)."""
        R, p = np.eye(3), np.zeros(3)
        W, dp = np.zeros((self.ng, 3)), np.zeros((self.ng, 3))
        for jn in self._joints_down_to(link):
            dp = dp + np.cross(W, R @ self.xyz[jn]) + self.dxyz[jn] @ R.T
            p = p + R @ self.xyz[jn]
            W = W + self.dw[jn] @ R.T
            R = R @ self.R[jn]
        return R, p, W, dp

    def _turn(self, ed, dphi: float, ddphi: np.ndarray) -> None:
        """The loop ends on ed.link turned by dphi about joint ed.joint's axis line (zero pose)."""
        Rp, pp, Wp, dpp = self._placement_zero(self.desc.joints[ed.joint].parent)
        a, da = self._axis(ed.joint)
        origin, dorigin = pp + Rp @ self.xyz[ed.joint], dpp + np.cross(Wp, Rp @ self.xyz[ed.joint]) + self.dxyz[ed.joint] @ Rp.T
        axis, daxis = Rp @ a, np.cross(Wp, Rp @ a) + da @ Rp.T
        Rl, pl, Wl, dpl = self._placement_zero(ed.link)
        c = Rl.T @ (origin - pl)
        dc = (-np.cross(Wl, origin - pl) + dorigin - dpl) @ Rl           # Rl^T (...) row-wise
        k = Rl.T @ axis
        dk = (-np.cross(Wl, axis) + daxis) @ Rl
        K, dK = cross_matrix(k), cross_matrix(dk)
        R = _unit_rotation(k, dphi)
        dR = (np.sin(dphi) * dK + (1.0 - np.cos(dphi)) * (dK @ K + K @ dK)
              + (K @ R)[None] * ddphi[:, None, None])
        for name in ed.loops:
            key = (name, ed.link)
            r, dr = self.loop[key] - c, self.dloop[key] - dc
            self.loop[key] = c + R @ r
            self.dloop[key] = dc + dR @ r + dr @ R.T

    def link_point(self, link: str, name: str):
        """A named point of a link (its frame): 'com', a joint of it or a loop end, with its
        derivative (the description's ``from``/``toward`` points)."""
        if name == "com":
            return self.com[link], self.dcom[link]
        j = self.desc.joints.get(name)
        if j is not None:
            if j.child == link:
                return np.zeros(3), np.zeros((self.ng, 3))
            if j.parent == link:
                return self.xyz[name], self.dxyz[name]
        return self.loop[(name, link)], self.dloop[(name, link)]

    def attachment(self, a):
        """An element end's (origin, direction) in its link's frame and their derivatives."""
        o, do = self.link_point(a.link, a.from_name)
        t, dt = self.link_point(a.link, a.toward_name)
        v = t - o
        nv = float(np.linalg.norm(v))
        u = v / nv
        dv = dt - do
        return o, u, do, (dv - np.outer(dv @ u, u)) / nv


class _Layout:
    """The tangent as the exact model sees it: the virtual joints (a moved joint placement) and
    every point of F (loop ends, element ends, link CGs) on Pinocchio's joints, with the joint
    frame offsets of their links.  Constant for one geometry."""

    def __init__(self, gear, tangent: _Tangent):
        m, desc = gear.model, tangent.desc
        nv = m.nv
        col_joint = np.zeros(nv, dtype=int)            # the Pinocchio joint of each column of q
        for j in range(1, m.njoints):
            col_joint[m.joints[j].idx_v] = j
        self.supports = [set(m.supports[j]) for j in range(m.njoints)]

        def moves(j: int) -> np.ndarray:              # 1 where q_i moves joint j's body
            return np.array([1.0 if col_joint[i] in self.supports[j] and col_joint[i] != 0 else 0.0
                             for i in range(nv)])

        def frame(link: str) -> tuple[int, pin.SE3]:
            f = m.frames[m.getFrameId(link, pin.FrameType.BODY)]
            return f.parentJoint, f.placement

        # virtual joints: every joint placement the geometric parameters move or turn
        self.virtual = []         # (joint id, parent's joint, parent link's R, origin in parent joint, dt, dw)
        for name in desc.joints:
            dt, dw = tangent.dxyz[name], tangent.dw[name]
            if not (dt.any() or dw.any()):
                continue
            if name not in gear.joint_names:
                raise GearFileError(f"{desc.path}: a geometric parameter moves the fixed joint '{name}': its "
                                    f"exact sensitivities are not available (make it a revolute joint held by "
                                    f"its neighbours, or do not differentiate that parameter)")
            jp, Fp = frame(desc.joints[name].parent)
            # its origin in the parent joint's frame: the virtual joint's place
            self.virtual.append((m.getJointId(name), jp, Fp.rotation.copy(), Fp.act(tangent.xyz[name]), dt, dw))
        # the columns a virtual joint transports: its joint's and its descendants'
        self.carried_cols = [np.array([1.0 if jid in self.supports[col_joint[i]] else 0.0 for i in range(nv)])
                             for jid, *_ in self.virtual]

        # points: (joint, link frame placement, value in the link frame, its tangent (ng, 3))
        pts = []
        for cl in gear.closures:
            for link in (cl.link1, cl.link2):
                j, F = frame(link)
                pts.append((j, F, tangent.loop[(cl.name, link)], tangent.dloop[(cl.name, link)]))
        self.n_loop_points = len(pts)
        self.elements = []                             # per end: (origin, dir, d origin, d dir)
        for tp in list(gear._springs) + list(gear._actuators):
            for a in tp.elem.ends:
                j, F = frame(a.link)
                o, u, do, du = tangent.attachment(a)
                self.elements.append((a.distance, o, u, do, du))
                pts.append((j, F, o, do))               # the distance is added per evaluation
        self.n_element_points = len(pts) - self.n_loop_points
        self.cg_mass, self.cg_dmass = [], []
        for link in desc.links:
            if tangent.mass[link] > 0.0:
                j, F = frame(link)
                pts.append((j, F, tangent.com[link], tangent.dcom[link]))
                self.cg_mass.append(tangent.mass[link])
                self.cg_dmass.append(tangent.dmass[link])
        self.cg_mass = np.array(self.cg_mass)
        self.cg_dmass = np.array(self.cg_dmass).reshape(len(self.cg_mass), tangent.ng)
        self.joint = [int(p[0]) for p in pts]
        self.frame_R = np.array([p[1].rotation for p in pts])
        self.frame_t = np.array([p[1].translation for p in pts])
        self.local = np.array([p[2] for p in pts])                     # link frame
        self.dlocal = np.array([p[3] for p in pts])                    # (n, ng, 3)
        self.support = np.array([moves(j) for j in self.joint])        # (n, nv)
        # which virtual joint carries which point / a planar loop's basis joint
        self.carries = np.array([[1.0 if jid in self.supports[j] else 0.0 for jid, *_ in self.virtual]
                                 for j in self.joint]).reshape(len(pts), len(self.virtual))
        self.planar = []
        for r, cl in enumerate(gear.closures):
            if cl.basis is not None:
                turns = np.array([1.0 if jid in self.supports[cl.basis_joint] else 0.0 for jid, *_ in self.virtual])
                self.planar.append((r, cl.rows, cl.basis_joint, cl.basis, moves(cl.basis_joint), turns))
        self.spatial = [(r, cl.rows) for r, cl in enumerate(gear.closures) if cl.basis is None]


class GeometricColumns:
    """Mixin of ``Gear`` (through ``ExactEquations``): the exact columns of dF/dp for its
    geometric parameters (``_exact_columns``, which ``differentiating`` asks for)."""

    def _geometric_layout(self) -> _Layout:
        """The tangent of this geometry (computed once per geometry: a variant at other values
        of the geometric parameters has other values here and computes its own)."""
        key = self._geo_values.tobytes()
        cached = self.__dict__.get("_tangent_cache")
        if cached is None or cached[0] != key or cached[1] is not self.model:
            values = dict(zip(self.geometric_parameters, map(float, self._geo_values)))
            tangent = _Tangent(self.root_description, self.geometric_parameters, values)
            cached = (key, self.model, _Layout(self, tangent))
            self._tangent_cache = cached
        return cached[2]

    def _exact_columns(self, x, p, which) -> np.ndarray:
        """dF/dp_k (nx, len(which)) at (x, p) of this model's geometry for the geometric parameters
        ``geometric_parameters[k]``, k in ``which``."""
        L = self._geometric_layout()
        m, d = self.model, self.data
        nq = self.nq
        x = np.asarray(x, float)
        q, lam = x[:nq], x[nq:]
        which = list(which)
        nk = len(which)
        pin.computeJointJacobians(m, d, q)
        J6 = d.J
        v, w = J6[:3], J6[3:]                                            # (3, nv) at the world origin
        values = self._values(p)
        # the points' offsets in their links (element ends: at their attachment distance)
        local = L.local.copy()
        dlocal = L.dlocal[:, which].copy()                               # (n, nk, 3)
        e0 = L.n_loop_points
        for e, (dist, o, u, do, du) in enumerate(L.elements):
            s = dist.resolve(values)
            local[e0 + e] = o + s * u
            dlocal[e0 + e] = do[which] + s * du[which]
        Rj = np.array([d.oMi[j].rotation for j in L.joint])              # (n, 3, 3)
        tj = np.array([d.oMi[j].translation for j in L.joint])
        Rw = Rj @ L.frame_R                                              # link frames, world
        P = np.einsum("nab,nb->na", Rj, L.frame_t) + np.einsum("nab,nb->na", Rw, local) + tj
        S = L.support                                                    # (n, nv)
        Px = cross_matrix(P)                                             # [P]x: w x P = -[P]x w
        JP = (v[None] - Px @ w) * S[:, None, :]                          # (n, 3, nv)

        # the points' velocities T (n, nk, 3) and their Jacobians' derivatives dJ (n, nk, 3, nv)
        T = np.einsum("nab,nkb->nka", Rw, dlocal)
        dJ = np.zeros((len(P), nk, 3, m.nv))
        omega_b = {}
        for iv, (jid, jp, Fp, origin, dt, dw) in enumerate(L.virtual):
            Rpl = d.oMi[jp].rotation @ Fp
            om = dw[which] @ Rpl.T                                       # (nk, 3) world
            vo = dt[which] @ Rpl.T - _cross(om, d.oMi[jp].act(origin))  # velocity of the world origin
            T += L.carries[:, iv][:, None, None] * (vo[None] + _cross(om[None], P[:, None, :]))
            # transported columns: (w x v_i + vo x w_i) + (w x w_i) x P, on the joints it carries
            Om = cross_matrix(om)
            dww = Om @ w                                                 # (nk, 3, nv)
            col = (Om @ v + cross_matrix(vo) @ w)[None] - Px[:, None] @ dww[None]     # (n, nk, 3, nv)
            dJ += col * L.carried_cols[iv]
            omega_b[iv] = (om, dww * L.carried_cols[iv])
        # w_i x T_P on the columns that move P
        dJ -= cross_matrix(T) @ w
        dJ *= S[:, None, None, :]

        out = np.zeros((self.nx, nk))
        Fq, Fc = out[:nq], out[nq:]
        # gravity at each link's CG: -m g0 . J_cg
        g0 = m.gravity.linear
        c0 = e0 + L.n_element_points
        if len(L.cg_mass):
            gJ = np.einsum("a,nav->nv", g0, JP[c0:])                     # (ncg, nv)
            gdJ = np.einsum("a,nkav->nkv", g0, dJ[c0:])
            Fq -= (np.einsum("n,nkv->vk", L.cg_mass, gdJ) + gJ.T @ L.cg_dmass[:, which])
        # loop closures
        for r, rows in L.spatial:
            a, b = 2 * r, 2 * r + 1
            la = lam[rows]
            Fq -= np.einsum("a,kav->vk", la, dJ[a] - dJ[b])
            Fc[rows] = (T[a] - T[b]).T
        for r, rows, bj, basis, sb, turns in L.planar:
            a, b = 2 * r, 2 * r + 1
            W = d.oMi[bj].rotation @ basis                               # (3, 2) world
            mu = W @ lam[rows]
            D, dD = P[a] - P[b], T[a] - T[b]                              # (3,), (nk, 3)
            wb = w * sb                                                  # the columns turning the basis
            ob = sum((turns[iv] * omega_b[iv][0] for iv in range(len(L.virtual))), np.zeros((nk, 3)))
            dwb = sum((turns[iv] * omega_b[iv][1] for iv in range(len(L.virtual))), np.zeros((nk, 3, m.nv))) * sb
            dmu = _cross(ob, mu)                                       # (nk, 3)
            Dx = cross_matrix(D)
            Jrow = (JP[a] - JP[b]) + Dx @ wb                             # (3, nv): Jd + D x w_b
            dJrow = (dJ[a] - dJ[b]) + cross_matrix(dD) @ wb + Dx @ dwb      # (nk, 3, nv)
            Fq -= (np.einsum("a,kav->vk", mu, dJrow) + (dmu @ Jrow).T)
            Fc[rows] = (W.T @ (dD + _cross(D, ob)).T)
        # force elements: phi u at end a, -phi u at end b
        for e, tp in enumerate(list(self._springs) + list(self._actuators)):
            a, b = e0 + 2 * e, e0 + 2 * e + 1
            Dv = P[a] - P[b]
            ln = float(np.linalg.norm(Dv))
            u = Dv / ln
            if e < len(self._springs):
                kk = tp.elem.stiffness.resolve(values)
                phi = kk * (ln - tp.elem.free_length.resolve(values))
            else:
                kk = 0.0
                phi = -tp.sign * tp.elem.force.resolve(values)
            dD = T[a] - T[b]
            df = kk * np.outer(dD @ u, u) + (phi / ln) * (dD - np.outer(dD @ u, u))        # (nk, 3)
            Fq += (phi * np.einsum("a,kav->vk", u, dJ[a] - dJ[b]) + (df @ (JP[a] - JP[b])).T)
        return out
