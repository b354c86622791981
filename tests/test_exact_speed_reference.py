"""Frozen reference: ``mlg_pin/model/exact.py`` as it was before the batched evaluation (issue 10,
part 6), kept verbatim apart from absolute imports and this docstring, so that
tests/test_exact_speed.py can check that the fast model gives the same numbers.  It holds no tests.
Do not "fix" or speed up this file: its value is that it does not change.

The exact model: the gear as a Pinocchio model with loop closures and force elements.

It implements ``mlg_pin.model.protocol.Model``: the equations, their analytic Jacobian, the
assembly of the loops and the observables.  The statics built on them (static states, the stop,
stiffness, tangents) are in ``mlg_pin.model.statics``; joint reactions in ``reactions``.

State and equations (the "exact model")
---------------------------------------
The state is ``x = (q, lam)``: the ``nq`` tree joint angles (Pinocchio's order, see
``Gear.joint_names``) and one Lagrange multiplier per kept closure equation.  The quasi-static
equilibrium ``F(x; p) = 0`` is::

    g(q) + sum_springs k (l - l_u) dl/dq - sum_actuators s F dl/dq - sum_moments M e_j - Jc(q)^T lam = 0
    c(q) = 0

``g`` is Pinocchio's generalized gravity (= dV_gravity/dq), ``l`` an element's length, ``s`` = +1
for a pushing actuator (-1 pulling), ``e_j`` the unit vector of the joint a moment acts on, and
``c`` the loop closures: the full 3-D point closure for B, and for H only the two components
normal to the lock knee's axis (the lock-link loop is planar, its third component is implied).
``lam`` is then the world force on the closure's first link at the closure point (for H, its two
in-plane components along ``Gear.closure_basis``); the second link gets the opposite force.

Everything is SI: radians, metres, newtons.  Parameters are the file's ``<mlg:parameter>``
elements, in file order (``Gear.param_names``); ``Gear.parameter_vector(**overrides)`` builds
a vector with some of them changed for one evaluation.

Over-centre angle: ``theta_ov`` = signed angle, about the lock knee's axis (as the URDF orients
it), from the upper lock link (H -> E) to the lower lock link (E -> P); ``theta_ov = theta_ov_ref -
q_knee``.  Zero when the lock links are straight; positive = above over-centre (the side the
unlock actuator drives the links to), negative = below (the side the spring pulls them to, onto
the stops).  The bundled URDF orients the knee axis so that this holds (docs/model.md).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pinocchio as pin

from mlg_pin.errors import AssemblyError, GearFileError
from mlg_pin.model.description import GearDescription, TwoPointElement, load_description
from mlg_pin.model.protocol import NamedParameters

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_I3 = np.eye(3)


def bundled_urdf() -> str:
    """Path of the bundled gear (``urdf/mlg.urdf`` of the source tree, or the installed copy)."""
    here = os.path.dirname(os.path.abspath(__file__))
    src = os.path.join(os.path.dirname(os.path.dirname(here)), "urdf", "mlg.urdf")
    if os.path.exists(src):
        return src
    return str(resources.files("mlg_pin") / "data" / "mlg.urdf")


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors, or for the columns of a 3 x n matrix b (np.cross is slow on tiny arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _hessian(h) -> np.ndarray:
    # Pinocchio hands back Eigen column-major data labelled C-contiguous (PINOCCHIO-NOTES 3).
    h = np.asarray(h)
    return h.reshape(-1).reshape(h.shape, order="F")


@dataclass(frozen=True)
class BodyPoint:
    """A point (or frame) fixed on a link: its Pinocchio joint and its placement w.r.t. that
    joint (links merged through fixed joints are offset from their joint)."""
    joint: int          # Pinocchio joint id
    body: pin.SE3       # point frame w.r.t. the joint


@dataclass(frozen=True)
class Closure:
    """One ``<loop_joint>``: the point ``end1`` on ``link1`` coincides with ``end2`` on ``link2``.

    ``rows`` are its equations in ``F``'s closure block.  A spatial closure keeps all three
    world components of end1 - end2; a planar one (``redundant_axis_of``: the revolute joint
    whose axis is normal to the loop's plane) keeps the two components along ``basis`` (3 x 2,
    in that joint's frame), its third being implied by the rest of the mechanism."""
    name: str
    link1: str
    link2: str
    end1: BodyPoint
    end2: BodyPoint
    rows: slice
    redundant_axis_of: str | None = None
    basis_joint: int | None = None
    basis: np.ndarray | None = None

    @property
    def n_equations(self) -> int:
        return self.rows.stop - self.rows.start


@dataclass(frozen=True)
class _TwoPoint:
    elem: TwoPointElement
    ends: tuple[BodyPoint, BodyPoint]
    sign: float         # actuators: +1 push, -1 pull


class Gear(NamedParameters):
    """A closed-loop gear: Pinocchio model + closures + force elements + named parameters.

    ``Gear.load(path)`` reads a URDF (default: the bundled gear).  Methods evaluate the
    equilibrium equations and their analytic Jacobian and assemble configurations.  A Gear holds one Pinocchio ``Data`` as workspace: it is not
    thread-safe (make one Gear per thread).
    """

    # ------------------------------------------------------------------ construction
    def __init__(self, description: GearDescription):
        self.description = desc = description
        try:
            self.model = pin.buildModelFromXML(desc.xml)
        except Exception as exc:  # Pinocchio's own message, on one line
            raise GearFileError(f"{desc.path}: Pinocchio cannot build the model ({str(exc).strip()})") from None
        self.model.gravity = pin.Motion(np.asarray(desc.gravity, float), np.zeros(3))
        self.data = self.model.createData()
        m = self.model
        self.nq = m.nq
        if m.nq != m.nv:
            raise GearFileError(f"{desc.path}: only revolute/prismatic joints are supported")
        self.joint_names = tuple(m.names[1:])
        self._jid = {n: m.getJointId(n) for n in self.joint_names}
        self._qidx = {n: m.joints[self._jid[n]].idx_q for n in self.joint_names}

        link_spec = self.body_point
        # closures: B-like (3 rows) and planar ones (2 rows normal to a joint axis)
        closures = []
        rows = 0
        for lp in desc.loops:
            s1 = link_spec(lp.link1, *lp.placement1)
            s2 = link_spec(lp.link2, *lp.placement2)
            if lp.redundant_axis_of is None:
                basis_joint, basis = None, None
                n = 3
            else:
                basis_joint = self._jid[lp.redundant_axis_of]
                axis = desc.joints[lp.redundant_axis_of].axis
                t1 = np.cross(axis, [1.0, 0, 0])
                if np.linalg.norm(t1) < 0.3:
                    t1 = np.cross(axis, [0, 1.0, 0])
                t1 /= np.linalg.norm(t1)
                t2 = np.cross(axis, t1)
                basis = np.column_stack([t1, t2])      # in the joint's frame
                n = 2
            closures.append(Closure(lp.name, lp.link1, lp.link2, s1, s2, slice(rows, rows + n),
                                    lp.redundant_axis_of, basis_joint, basis))
            rows += n
        self.closures = tuple(closures)
        self.nc = rows
        self.nx = self.nq + self.nc
        self.geometry_rows = slice(self.nq, self.nx)     # the closures
        self.force_rows = slice(0, self.nq)              # the generalized force balance

        self._init_parameters()

        def two_point(e: TwoPointElement) -> _TwoPoint:
            ends = tuple(link_spec(a.link) for a in e.ends)
            return _TwoPoint(e, ends, 1.0 if e.action == "push" else -1.0)

        self._springs = [two_point(e) for e in desc.springs]
        self._actuators = [two_point(e) for e in desc.actuators]
        self._moments = [(self._qidx[jm.joint], jm.moment) for jm in desc.joint_moments]
        theta1_joint = desc.roles.retraction_joint or self.joint_names[0]
        self._theta1_q = self._qidx[theta1_joint]

        oc = desc.overcentre
        self._knee_q = self._qidx[oc.knee]
        self._knee_jid = self._jid[oc.knee]
        self._lower_root = link_spec(oc.lower_link)   # P: the lower lock link frame origin
        self._knee_point = link_spec(oc.upper_link)          # knee joint origin = upper link frame origin
        # far end of the upper lock link: the loop end on it
        far = [lp for lp in desc.loops if oc.upper_link in (lp.link1, lp.link2)]
        if not far:
            raise GearFileError(f"{desc.path}: no loop_joint closes the upper lock link '{oc.upper_link}'")
        lp = far[0]
        self._upper_far = link_spec(oc.upper_link, *(lp.placement1 if lp.link1 == oc.upper_link else lp.placement2))
        self.theta_ov_ref = self._overcentre_from_points(np.zeros(self.nq))

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> "Gear":
        return cls(load_description(bundled_urdf() if path is None else path))

    # ------------------------------------------------------------------ kinematics
    def q_index(self, joint: str) -> int:
        """Position of a tree joint's angle in q."""
        return self._qidx[joint]

    def joint_id(self, joint: str) -> int:
        """Pinocchio's id of a tree joint."""
        return self._jid[joint]

    def body_point(self, link: str, local_xyz=np.zeros(3), local_rpy=np.zeros(3)) -> BodyPoint:
        """A frame fixed on ``link`` at (xyz, rpy) in the link's frame."""
        m = self.model
        fid = m.getFrameId(link, pin.FrameType.BODY)
        if fid >= len(m.frames):
            raise GearFileError(f"{self.description.path}: link '{link}' is not in the Pinocchio model")
        f = m.frames[fid]
        M = pin.SE3(pin.rpy.rpyToMatrix(*local_rpy), np.asarray(local_xyz, float))
        return BodyPoint(f.parentJoint, f.placement * M)

    def position(self, s: BodyPoint, r: np.ndarray | None = None) -> np.ndarray:
        """World position of a body point (or of the offset r in its frame); the kinematics of
        ``self.data`` must be current."""
        return self._pos(s, r)

    def _kinematics(self, q: np.ndarray) -> None:
        pin.computeJointJacobians(self.model, self.data, q)

    def _pos(self, s: BodyPoint, r: np.ndarray | None = None) -> np.ndarray:
        M = self.data.oMi[s.joint] * s.body
        return M.translation.copy() if r is None else M.act(r)

    def _placement(self, s: BodyPoint, r: np.ndarray | None) -> pin.SE3:
        return s.body if r is None else s.body * pin.SE3(_I3, r)

    def _jac(self, s: BodyPoint, r=None) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, s.joint, self._placement(s, r), LWA)[:3]

    def _hess(self, s: BodyPoint, r=None) -> np.ndarray:
        return _hessian(pin.getFrameKinematicHessian(self.model, self.data, s.joint, self._placement(s, r), LWA))[:3]

    def _overcentre_from_points(self, q: np.ndarray) -> float:
        pin.forwardKinematics(self.model, self.data, q)
        P = self._pos(self._lower_root)
        E = self._pos(self._knee_point)
        H = self._pos(self._upper_far)
        axis = self.data.oMi[self._knee_jid].rotation @ self.description.joints[self.description.overcentre.knee].axis
        v5, v4 = E - H, P - E
        return math.atan2(float(np.dot(_cross(v5, v4), axis)), float(np.dot(v5, v4)))

    def overcentre_angle(self, x: np.ndarray) -> float:
        """theta_ov (rad) of a state or configuration; positive above over-centre."""
        return self.theta_ov_ref - float(x[self._knee_q])

    def overcentre_gradient(self) -> np.ndarray:
        """d theta_ov / dq (constant)."""
        g = np.zeros(self.nq)
        g[self._knee_q] = -1.0
        return g

    def with_overcentre_angle(self, q: np.ndarray, theta_ov: float) -> np.ndarray:
        """A copy of q with the knee set so that theta_ov(q) = theta_ov (loops not closed)."""
        q = np.array(q[: self.nq], float)
        q[self._knee_q] = self.theta_ov_ref - theta_ov
        return q

    def retraction_angle(self, x: np.ndarray) -> float:
        """theta1 (rad): the angle of the strut joint (the retraction moment's), positive retracting."""
        return float(x[self._theta1_q])

    def retraction_gradient(self) -> np.ndarray:
        """d theta1 / dq (constant)."""
        g = np.zeros(self.nq)
        g[self._theta1_q] = 1.0
        return g

    def stop_column(self, x: np.ndarray) -> np.ndarray:
        """dF/dr of the over-centre stop's reaction r (positive pushing theta_ov up): a generalized
        force r * d theta_ov/dq, which enters F = dV/dq - (applied forces) with a minus."""
        s = np.zeros(self.nx)
        s[: self.nq] = -self.overcentre_gradient()
        return s

    def state_scale(self) -> np.ndarray:
        """Typical magnitudes of the state components (rad, N): for norms and continuation."""
        w = self.model.gravity.linear
        weight = float(sum(inert.mass for inert in self.model.inertias)) * float(np.linalg.norm(w))
        return np.concatenate([np.ones(self.nq), np.full(self.nc, max(weight, 1.0))])

    def closure_error(self, q: np.ndarray) -> np.ndarray:
        """The closure equations c(q) (m) of every loop."""
        pin.forwardKinematics(self.model, self.data, q)
        return self._closures(q, need_jac=False)[0]

    def closure_equations(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """c(q) (m), its Jacobian Jc (nc x nq) and per-closure data (closure, gap, gap Jacobian,
        world basis W or None, basis joint's angular Jacobian or None)."""
        pin.computeJointJacobians(self.model, self.data, q)
        return self._closures(q, need_jac=True)

    def closure_basis(self, cl: Closure) -> np.ndarray | None:
        """A planar closure's two kept directions in the world (3 x 2); kinematics current."""
        if cl.basis is None:
            return None
        return self.data.oMi[cl.basis_joint].rotation @ cl.basis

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

    # ------------------------------------------------------------------ force elements
    def _element_geometry(self, tp: _TwoPoint, vals, need_hess: bool):
        a_att, b_att = tp.elem.ends
        ra, rb = a_att.local_point(vals), b_att.local_point(vals)
        pa, pb = self._pos(tp.ends[0], ra), self._pos(tp.ends[1], rb)
        d = pa - pb
        length = float(np.linalg.norm(d))
        if length < 1e-9:
            raise AssemblyError(f"the two ends of '{tp.elem.name}' coincide: its direction is undefined")
        u = d / length
        Ja, Jb = self._jac(tp.ends[0], ra), self._jac(tp.ends[1], rb)
        Jd = Ja - Jb
        Jl = u @ Jd
        out = dict(ra=ra, rb=rb, pa=pa, pb=pb, d=d, l=length, u=u, Jd=Jd, Jl=Jl)
        if need_hess:
            Hd = self._hess(tp.ends[0], ra) - self._hess(tp.ends[1], rb)
            P = _I3 - np.outer(u, u)
            out["Hl"] = (Jd.T @ P @ Jd) / length + np.einsum("a,aik->ik", u, Hd)
        return out

    def element_points(self, q: np.ndarray, p: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World positions of both ends of every spring and actuator, by element name."""
        pin.forwardKinematics(self.model, self.data, q)
        vals = self._values(p)
        out = {}
        for tp in self._springs + self._actuators:
            ra, rb = tp.elem.ends[0].local_point(vals), tp.elem.ends[1].local_point(vals)
            out[tp.elem.name] = (self._pos(tp.ends[0], ra), self._pos(tp.ends[1], rb))
        return out

    # ------------------------------------------------------------------ equilibrium equations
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

    # ------------------------------------------------------------------ energy (for checks)
    def potential_energy(self, q: np.ndarray, p: np.ndarray) -> float:
        """Total potential (J): gravity + springs - actuator work - moment work (M * angle)."""
        m, d = self.model, self.data
        vals = self._values(p)
        V = float(pin.computePotentialEnergy(m, d, q))   # runs forward kinematics
        for tp in self._springs:
            ra, rb = tp.elem.ends[0].local_point(vals), tp.elem.ends[1].local_point(vals)
            length = np.linalg.norm(self._pos(tp.ends[0], ra) - self._pos(tp.ends[1], rb))
            V += 0.5 * tp.elem.stiffness.resolve(vals) * (length - tp.elem.free_length.resolve(vals)) ** 2
        for tp in self._actuators:
            ra, rb = tp.elem.ends[0].local_point(vals), tp.elem.ends[1].local_point(vals)
            length = np.linalg.norm(self._pos(tp.ends[0], ra) - self._pos(tp.ends[1], rb))
            V -= tp.sign * tp.elem.force.resolve(vals) * length
        for qi, ref in self._moments:
            V -= ref.resolve(vals) * q[qi]
        return V

    # ------------------------------------------------------------------ assembly
    def assemble(self, theta_ov: float | None = None, theta1: float | None = None,
                 mode: str | None = None, seed: np.ndarray | None = None,
                 tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
        """Close the loops by Newton: return q with theta_ov (rad) or theta1 (rad) prescribed.

        ``theta_ov`` fixes the lock-link knee (it is a global coordinate of the mechanism).  With
        ``theta1`` give ``mode`` = "above" or "below" (lock links above/below over-centre): the
        solve starts from theta_ov = +/-35 deg and keeps that side.
        """
        if (theta_ov is None) == (theta1 is None):
            raise ValueError("assemble needs exactly one of theta_ov or theta1")
        q = np.zeros(self.nq) if seed is None else np.array(seed[: self.nq], float)
        if theta_ov is not None:
            return self._assemble_overcentre(float(theta_ov), q, tol, max_iter)
        if mode not in ("above", "below"):
            raise ValueError("assemble(theta1=...) needs mode='above' or mode='below'")
        sign = 1.0 if mode == "above" else -1.0
        if seed is None:
            q = self._assemble_overcentre(sign * math.radians(35.0), q, tol, max_iter)
        i1 = self._theta1_q
        fixed = np.zeros(self.nq)
        fixed[i1] = 1.0
        q = self._newton_closure(q, fixed, float(theta1), i1, tol, max_iter,
                                 what=f"theta1 = {math.degrees(theta1):.3f} deg ({mode})")
        if np.sign(self.overcentre_angle(q)) != sign:
            raise AssemblyError(f"no {mode}-over-centre assembly near theta1 = {math.degrees(theta1):.3f} deg")
        return q

    def _assemble_overcentre(self, target, q, tol, max_iter):
        # walk theta_ov to the target in steps of at most 10 deg: each solve starts close
        start = self.overcentre_angle(q)
        n = max(1, int(math.ceil(abs(target - start) / math.radians(10.0))))
        grad = -self.overcentre_gradient()
        for i in range(1, n + 1):
            t = start + (target - start) * i / n
            q = self._newton_closure(q, grad, self.theta_ov_ref - t, self._knee_q, tol, max_iter,
                                     what=f"theta_ov = {math.degrees(t):.3f} deg")
        return q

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

