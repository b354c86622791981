"""The exact model: the gear as a Pinocchio model with loop closures and force elements.

It implements ``mlg_pin.model.protocol.Model``: the equations and their analytic Jacobian
(``exact_equations``, a mixin of ``Gear``), the assembly of the loops and the observables.  The
statics built on them (static states, the stop, stiffness, tangents) are in
``mlg_pin.model.statics``; joint reactions in ``reactions``.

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
normal to the lock knee's axis (the lock-link loop is planar, its third component is implied;
since nothing would enforce it in a geometry that is not, every returned solution is checked to
drop at most ``PLANAR_GAP_TOL``, else ``PlanarityError``).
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

Evaluation
----------
One evaluation is one Pinocchio pass (``computeJointJacobians`` and the gravity terms); every
point the equations use (closure ends, spring and actuator ends) comes out of it in batch: world
positions as one constant linear map of ``data.oMi``, position Jacobians from the joint
Jacobians ``data.J``, and second derivatives in closed form (``ExactEquations._evaluate``).
The constants of that map are set up once (``BatchedPoints._init_batch``).
"""
from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from ..errors import AssemblyError, GearFileError, InputError, PlanarityError, one_line
from . import checks
# the bundled files' lookup is ``bundled``'s; importable from here as before (mlg_pin.model.exact)
from .bundled import BUNDLED_FILES, bundled_file, bundled_urdf, is_bundled  # noqa: F401
from .description import GearDescription, TwoPointElement, load_description
from .exact_equations import ExactEquations
from .frames import cross
from .points import PLANAR_GAP_TOL, BatchedPoints, BodyPoint, Closure, ElementEnds, kinematic_hessian
from .protocol import NamedParameters
from .variant import GeometryVariants

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_I3 = np.eye(3)


class Gear(GeometryVariants, NamedParameters, BatchedPoints, ExactEquations):
    """A closed-loop gear: Pinocchio model + closures + force elements + named parameters.

    ``Gear.load(path)`` reads a URDF (default: the bundled gear).  Methods evaluate the
    equilibrium equations and their analytic Jacobian and assemble configurations.  A Gear holds
    one Pinocchio ``Data`` as workspace (and numpy views into it): it is not thread-safe (make
    one Gear per thread).
    """

    #: names of attributes holding constants of this gear's geometry computed lazily (by the
    #: exact geometric columns of dF/dp): a variant at another geometry drops them, so that it
    #: computes its own
    _GEOMETRY_CACHES: tuple[str, ...] = ("_tangent_cache",)

    # ------------------------------------------------------------------ construction
    def __init__(self, description: GearDescription):
        self.description = desc = description
        try:
            self.model = pin.buildModelFromXML(desc.xml)
        except Exception as exc:  # Pinocchio's own message, on one line
            raise GearFileError(f"{desc.path}: Pinocchio cannot build the model ({one_line(exc)})") from None
        self.data = self.model.createData()
        self._check_masses()
        m = self.model
        self.nq = m.nq
        if m.nq != m.nv:
            raise GearFileError(f"{desc.path}: only revolute/prismatic joints are supported")
        self.joint_names = tuple(m.names[1:])
        self._jid = {n: m.getJointId(n) for n in self.joint_names}
        self._qidx = {n: m.joints[self._jid[n]].idx_q for n in self.joint_names}

        link_spec = self.body_point
        self.closures = self._build_closures()
        self.nc = sum(cl.n_equations for cl in self.closures)
        self.nx = self.nq + self.nc
        self.geometry_rows = slice(self.nq, self.nx)     # the closures
        self.force_rows = slice(0, self.nq)              # the generalized force balance

        self._init_parameters()
        self._init_gravity()
        self._springs, self._actuators = self._build_elements()
        self._moments = [(self._qidx[jm.joint], jm.moment) for jm in desc.joint_moments]
        theta1_joint = desc.roles.retraction_joint or self.joint_names[0]
        self._theta1_q = self._qidx[theta1_joint]

        oc = desc.overcentre
        self._knee_q = self._qidx[oc.knee]
        self._knee_jid = self._jid[oc.knee]
        self._lower_root = link_spec(oc.lower_link)   # P: the lower lock link frame origin
        self._knee_point = link_spec(oc.upper_link)          # knee joint origin = upper link frame origin
        self._upper_far = self._upper_far_point()
        self._init_batch()
        self.theta_ov_ref = self._overcentre_from_points(np.zeros(self.nq))
        self._init_planarity()
        self._check_one_degree_of_freedom()
        self._check_planar_at_load()

    def _build_closures(self) -> tuple[Closure, ...]:
        """The description's loops as closures: B-like (3 rows) and planar ones (2 rows normal to a
        joint axis), their ends on the model's bodies."""
        desc = self.description
        closures = []
        rows = 0
        for lp in desc.loops:
            s1 = self.body_point(lp.link1, *lp.placement1)
            s2 = self.body_point(lp.link2, *lp.placement2)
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
        return tuple(closures)

    def _build_elements(self) -> tuple[list[ElementEnds], list[ElementEnds]]:
        """The description's springs and actuators with their ends on the model's bodies."""
        def two_point(e: TwoPointElement) -> ElementEnds:
            ends = tuple(self.body_point(a.link) for a in e.ends)
            return ElementEnds(e, ends, 1.0 if e.action == "push" else -1.0)

        return [two_point(e) for e in self.description.springs], [two_point(e) for e in self.description.actuators]

    def _upper_far_point(self) -> BodyPoint:
        """The far end of the upper lock link (H): the loop end on it."""
        desc, oc = self.description, self.description.overcentre
        far = [lp for lp in desc.loops if oc.upper_link in (lp.link1, lp.link2)]
        if not far:
            raise GearFileError(f"{desc.path}: no loop_joint closes the upper lock link '{oc.upper_link}'")
        lp = far[0]
        return self.body_point(oc.upper_link, *(lp.placement1 if lp.link1 == oc.upper_link else lp.placement2))

    def _init_planarity(self) -> None:
        """The planarity check's one linear map: for each planar closure, its gap d = end1 - end2
        and its normal n (the basis joint's axis, world) as 6 rows of a map of X (``_placements``),
        so that the dropped components d . n cost one small product.  The part a geometry does
        not move once; the ends' offsets on their bodies in ``_set_planar_ends``."""
        self._planar = tuple(cl for cl in self.closures if cl.basis is not None)
        G = np.zeros((6 * len(self._planar), 12 * self.model.njoints))
        # S: how the ends' offsets t (closure r, end e, component b: column 6 r + 3 e + b) enter G
        S = np.zeros((G.shape[0], G.shape[1], 6 * len(self._planar)))
        for r, cl in enumerate(self._planar):
            for e, (bp, sign) in enumerate(((cl.end1, 1.0), (cl.end2, -1.0))):   # world point R_j t + o_j, times sign
                j = 12 * bp.joint
                for a in range(3):
                    G[6 * r + a, j + 9 + a] += sign
                    for b in range(3):
                        S[6 * r + a, j + a + 3 * b, 6 * r + 3 * e + b] += sign
            n = np.cross(cl.basis[:, 0], cl.basis[:, 1])      # unit: the basis is orthonormal
            for a in range(3):
                G[6 * r + 3 + a, 12 * cl.basis_joint + a: 12 * cl.basis_joint + 9: 3] = n
        self._G_planar_fixed = G
        S = S.reshape(G.size, 6 * len(self._planar))
        touched = np.flatnonzero(S.any(axis=1))       # (the rotation entries of the ends' joints)
        self._G_planar_ends = (touched, S[touched])
        self._set_planar_ends()

    def _set_planar_ends(self) -> None:
        """``_G_planar``: the fixed part plus each planar closure's ends' offsets t on their bodies
        (one product: the entries t goes to are zero in the fixed part, and each is one t or the
        sum of two, rounded once)."""
        t = np.array([(cl.end1.translation, cl.end2.translation) for cl in self._planar]).reshape(-1)
        touched, S = self._G_planar_ends
        G = self._G_planar_fixed.copy()
        G.flat[touched] = S @ t
        self._G_planar = G

    def _check_masses(self) -> None:
        """Pinocchio's URDF parser drops an <inertial> it cannot read and carries on (the link
        becomes massless, with a message on stderr at most): each joint's mass in the model must
        be the sum of its links' masses in the file."""
        m, desc = self.model, self.description
        want = np.zeros(m.njoints)
        on = [[] for _ in range(m.njoints)]
        for li in desc.links.values():
            fid = m.getFrameId(li.name, pin.FrameType.BODY)
            if fid < len(m.frames):
                j = m.frames[fid].parentJoint
                want[j] += li.mass
                on[j].append(li.name)
        for j in range(m.njoints):
            got = float(m.inertias[j].mass)
            if not abs(got - want[j]) <= 1e-9 * max(1.0, want[j]):
                raise GearFileError(f"{desc.path}: Pinocchio read {got:g} kg for link(s) {', '.join(on[j])} where "
                                    f"the URDF says {want[j]:g} kg: its parser dropped an <inertial>")

    def _check_one_degree_of_freedom(self) -> None:
        """The analyses follow a one-degree-of-freedom mechanism (theta_ov drives it): the joints
        minus the closure equations must leave one.  A planar loop closed with all three
        components (no mlg:redundant_axis_of) leaves none, and every assembly would be singular:
        refused here, naming the loop whose three rows span only a plane at the zero pose."""
        dof = self.nq - self.nc
        if dof == 1:
            return
        hint = ""
        oc = self.description.overcentre
        if dof < 1 and oc is not None:
            # the usual cause: the loop that closes the lock links (which move in the side-stay
            # plane) written as a full point closure; its redundant axis is the lock knee's
            lock_links = {oc.lower_link, oc.upper_link}
            for cl in self.closures:
                if cl.basis is None and {cl.link1, cl.link2} & lock_links:
                    hint = (f"; if loop '{cl.name}' lies in the plane of the lock links, add "
                            f"mlg:redundant_axis_of=\"{oc.knee}\" to its <loop_joint>")
                    break
        raise GearFileError(f"{self.description.path}: the loops leave {dof} degrees of freedom ({self.nq} joints, "
                            f"{self.nc} closure equations); the analyses need exactly one{hint}")

    def _check_planar_at_load(self, seed: np.ndarray | None = None) -> None:
        """Refuse at once a file whose planar loops close in-plane but not out of it: close the
        loops with every joint but the knee's started at 0 (or at ``seed``) and the knee held
        there (the zero pose of a file written assembled, like the bundled one); a file whose
        zero pose is far from closing is checked at its first assembly instead.

        A variant (``mlg_pin.model.variant``) gives as ``seed`` its file's closed zero pose moved
        by the first-order change of its geometry: the loops closed from there to 1e-9 m (one
        Newton step, where 1e-12 m takes two or three) decide a gap below 99 % of the tolerance
        (the gap at a pose 1e-9 m from the closed one is within ~1e-9 m of its value there, a
        thousandth of the 1 % margin); only a gap beyond that, or loops that do not close, take
        the full check, which refuses with the same line as the built gear."""
        if not self._planar:
            return
        if seed is not None:
            near = self._closed_zero_pose(seed, 1e-9)
            # the kinematics are the returned pose's (Newton's last evaluation)
            if near is not None:
                if all(abs(gap) <= 0.99 * PLANAR_GAP_TOL for gap in self._planar_gaps()):
                    return
                seed = near
        q = self._closed_zero_pose(seed)
        if q is not None:
            self._check_planarity(q, "the file's zero pose")

    def _closed_zero_pose(self, seed: np.ndarray | None = None, tol: float = 1e-12) -> np.ndarray | None:
        """The zero pose with the loops closed (to ``tol``, m) and the knee held at 0, from
        ``seed`` (default: every joint at 0); None if it does not close."""
        try:
            return self._newton_closure(np.zeros(self.nq) if seed is None else seed, -self.overcentre_gradient(),
                                        0.0, self._knee_q, tol, 20, "the zero pose")
        except AssemblyError:
            return None

    @classmethod
    def load(cls, path: str | os.PathLike | None = None,
             xacro_args: dict[str, str] | None = None) -> "Gear":
        return cls(load_description(bundled_urdf() if path is None else path, xacro_args))

    # ------------------------------------------------------------------ kinematics
    def q_index(self, joint: str) -> int:
        """Position of a tree joint's angle in q."""
        return self._qidx[self._known_joint(joint)]

    def joint_id(self, joint: str) -> int:
        """Pinocchio's id of a tree joint."""
        return self._jid[self._known_joint(joint)]

    def _known_joint(self, joint: str) -> str:
        if not isinstance(joint, str) or joint not in self._jid:
            raise InputError(f"unknown joint {str(joint)[:40]!r} (the gear has: {', '.join(self.joint_names)})")
        return joint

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

    def _pos(self, s: BodyPoint, r: np.ndarray | None = None) -> np.ndarray:
        M = self.data.oMi[s.joint] * s.body
        return M.translation.copy() if r is None else M.act(r)

    def _placement(self, s: BodyPoint, r: np.ndarray | None) -> pin.SE3:
        return s.body if r is None else s.body * pin.SE3(_I3, r)

    def _jac(self, s: BodyPoint, r=None) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, s.joint, self._placement(s, r), LWA)[:3]

    def _hess(self, s: BodyPoint, r=None) -> np.ndarray:
        H = pin.getFrameKinematicHessian(self.model, self.data, s.joint, self._placement(s, r), LWA)
        return kinematic_hessian(H)[:3]

    def _overcentre_from_points(self, q: np.ndarray) -> float:
        pin.forwardKinematics(self.model, self.data, q)
        P = self._pos(self._lower_root)
        E = self._pos(self._knee_point)
        H = self._pos(self._upper_far)
        axis = self.data.oMi[self._knee_jid].rotation @ self.description.joints[self.description.overcentre.knee].axis
        v5, v4 = E - H, P - E
        return math.atan2(float(np.dot(cross(v5, v4), axis)), float(np.dot(v5, v4)))

    def overcentre_angle(self, x: np.ndarray) -> float:
        """theta_ov (rad) of a state or configuration; positive above over-centre."""
        return self.theta_ov_ref - self._coordinate(x, self._knee_q, "overcentre_angle")

    def _coordinate(self, x, i: int, what: str) -> float:
        # one entry of a state: the cheap observables check only what they read
        try:
            v = float(x[i])
        except (IndexError, TypeError, ValueError):
            raise InputError(f"{what}: x must be a configuration or a state (at least {self.nq} numbers)") from None
        if not math.isfinite(v):
            raise InputError(f"{what}: x[{i}] = {v} is not finite")
        return v

    def overcentre_gradient(self) -> np.ndarray:
        """d theta_ov / dq (constant)."""
        g = np.zeros(self.nq)
        g[self._knee_q] = -1.0
        return g

    def with_overcentre_angle(self, q: np.ndarray, theta_ov: float) -> np.ndarray:
        """A copy of q with the knee set so that theta_ov(q) = theta_ov (loops not closed)."""
        q = checks.configuration(self, q, "with_overcentre_angle: q")
        q[self._knee_q] = self.theta_ov_ref - checks.number(theta_ov, "with_overcentre_angle: theta_ov (rad)")
        return q

    def retraction_angle(self, x: np.ndarray) -> float:
        """theta1 (rad): the angle of the strut joint (the retraction moment's), positive retracting."""
        return self._coordinate(x, self._theta1_q, "retraction_angle")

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
        """Typical magnitudes of the state components (rad, N): for norms and continuation (the
        weight at the file's gravity: not the load factor of the last evaluation)."""
        w = self._gravity_unit
        weight = float(sum(inert.mass for inert in self.model.inertias)) * float(np.linalg.norm(w))
        return np.concatenate([np.ones(self.nq), np.full(self.nc, max(weight, 1.0))])

    # ------------------------------------------------------------------ planarity
    def closure_gaps(self, q: np.ndarray) -> list[tuple[Closure, float, float | None]]:
        """Per loop, at the configuration q: (closure, the 3-D distance between its two points
        (m), and for a planar loop the component its equations drop (m, signed: along its basis
        joint's axis), else None).  At a solution a planar loop's distance is that component."""
        q = checks.configuration(self, q, "closure_gaps: q")
        pin.forwardKinematics(self.model, self.data, q)
        P1 = (self._M_closure_points[self._y_points.start:] @ self._placements()).reshape(-1, 4)
        D = P1[0::2, :3] - P1[1::2, :3]
        dropped = dict(zip((cl.name for cl in self._planar), self._planar_gaps()))
        return [(cl, float(np.linalg.norm(D[i])), dropped.get(cl.name)) for i, cl in enumerate(self.closures)]

    def check_planarity(self, q: np.ndarray, what: str) -> None:
        """Raise PlanarityError if a planar loop's dropped component exceeds PLANAR_GAP_TOL at the
        configuration q (a solution of its kept equations); ``what`` says which solution."""
        self._check_planarity(checks.configuration(self, q, "check_planarity: q"), what)

    def check_solution(self, x: np.ndarray, what: str) -> None:
        """``check_planarity`` of a state's configuration (the statics' returned solutions)."""
        self._check_planarity(checks.configuration(self, x, "check_solution: x"), what)

    def _check_planarity(self, q: np.ndarray, what: str) -> None:
        if not self._planar:
            return
        pin.forwardKinematics(self.model, self.data, q)
        for cl, gap in zip(self._planar, self._planar_gaps()):
            if not abs(gap) <= PLANAR_GAP_TOL:            # (NaN fails too)
                self._planarity_error(cl, abs(gap), q, what)

    def _planarity_error(self, cl: Closure, gap: float, q: np.ndarray, what: str):
        raise PlanarityError(
            f"{self.description.path}: loop '{cl.name}': the dropped out-of-plane component is {gap:.2e} m "
            f"(> {PLANAR_GAP_TOL:.0e} m) at {what} (theta_ov = {math.degrees(self.overcentre_angle(q)):.2f} deg): "
            f"the geometry is no longer planar; both ends of the loop must stay in the plane normal to the "
            f"'{cl.redundant_axis_of}' axis")

    def _planar_gaps(self) -> list[float]:
        """The dropped component (m) of each planar closure (``_planar``): its gap along the loop's
        normal, the basis joint's axis turned into the world; forward kinematics current."""
        Y = self._G_planar @ self._placements()
        return [float(Y[r: r + 3] @ Y[r + 3: r + 6]) for r in range(0, len(Y), 6)]

    def closure_basis(self, cl: Closure) -> np.ndarray | None:
        """A planar closure's two kept directions in the world (3 x 2); kinematics current."""
        if cl.basis is None:
            return None
        return self.data.oMi[cl.basis_joint].rotation @ cl.basis

    # ------------------------------------------------------------------ force elements
    def _element_geometry(self, tp: ElementEnds, vals, need_hess: bool = False):
        """One element's geometry from per-point Pinocchio calls, for reports (``reactions``):
        end offsets ra, rb (link frames), world ends pa, pb, d = pa - pb, length l, unit u, and
        with the joint Jacobians current Jd, Jl = dl/dq (and Hl = d2l/dq2 if ``need_hess``,
        after computeJointKinematicHessians).  The equations use the batch in ``_evaluate``."""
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
        q = checks.configuration(self, q, "element_points: q")
        vals = self._values(checks.parameters(self, p, "element_points: p"))
        pin.forwardKinematics(self.model, self.data, q)
        out = {}
        for tp in self._springs + self._actuators:
            ra, rb = tp.elem.ends[0].local_point(vals), tp.elem.ends[1].local_point(vals)
            out[tp.elem.name] = (self._pos(tp.ends[0], ra), self._pos(tp.ends[1], rb))
        return out

    # ------------------------------------------------------------------ energy (for checks)
    def potential_energy(self, q: np.ndarray, p: np.ndarray) -> float:
        """Total potential (J): gravity + springs - actuator work - moment work (M * angle)."""
        m, d = self.model, self.data
        q = checks.configuration(self, q, "potential_energy: q")
        p = checks.parameters(self, p, "potential_energy: p")
        vals = self._values(p)
        self.apply_gravity(p)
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
        solve starts from theta_ov = +/-35 deg and keeps that side.  The result is checked:
        every planar loop's dropped component within ``PLANAR_GAP_TOL`` (else PlanarityError).
        """
        theta_ov = checks.optional_number(theta_ov, "assemble: theta_ov (rad)")
        theta1 = checks.optional_number(theta1, "assemble: theta1 (rad)")
        seed = checks.seed(self, seed, "assemble: seed")
        tol = checks.positive(tol, "assemble: tol")
        max_iter = checks.count(max_iter, "assemble: max_iter")
        q = self._assemble(theta_ov, theta1, mode, seed, tol, max_iter)
        self._check_planarity(q, "the assembly")
        return q

    def assemble_with_jacobian(self, theta_ov: float, seed: np.ndarray | None = None,
                               tol: float = 1e-12, max_iter: int = 50) -> tuple[np.ndarray, np.ndarray]:
        """``assemble(theta_ov, seed=seed)`` and the closures' Jacobian dc/dq (nc x nq) at the
        configuration returned: the one Newton evaluated there to accept it, so that the
        configuration's tangent (``statics.configuration_tangent``) costs no further evaluation."""
        theta_ov = checks.optional_number(theta_ov, "assemble_with_jacobian: theta_ov (rad)")
        seed = checks.seed(self, seed, "assemble_with_jacobian: seed")
        tol = checks.positive(tol, "assemble_with_jacobian: tol")
        max_iter = checks.count(max_iter, "assemble_with_jacobian: max_iter")
        if theta_ov is None:
            raise InputError("assemble_with_jacobian needs theta_ov")
        Jc = np.empty((self.nc, self.nq))
        q = np.zeros(self.nq) if seed is None else np.array(seed[: self.nq], float)
        q = self._assemble_overcentre(theta_ov, q, tol, max_iter, Jc)
        self._check_planarity(q, "the assembly")
        return q, Jc

    def _assemble(self, theta_ov, theta1, mode, seed, tol, max_iter) -> np.ndarray:
        """``assemble`` on checked arguments, without the planarity check (``mlg info`` shows the
        gaps of a gear that fails it)."""
        if (theta_ov is None) == (theta1 is None):
            raise InputError("assemble needs exactly one of theta_ov or theta1")
        q = np.zeros(self.nq) if seed is None else np.array(seed[: self.nq], float)
        if theta_ov is not None:
            return self._assemble_overcentre(theta_ov, q, tol, max_iter)
        if mode not in ("above", "below"):
            raise InputError("assemble(theta1=...) needs mode='above' or mode='below'")
        sign = 1.0 if mode == "above" else -1.0
        if seed is None:
            q = self._assemble_overcentre(sign * math.radians(35.0), q, tol, max_iter)
        i1 = self._theta1_q
        fixed = np.zeros(self.nq)
        fixed[i1] = 1.0
        q = self._newton_closure(q, fixed, theta1, i1, tol, max_iter,
                                 what=f"theta1 = {math.degrees(theta1):.3f} deg ({mode})")
        if np.sign(self.overcentre_angle(q)) != sign:
            raise AssemblyError(f"no {mode}-over-centre assembly near theta1 = {math.degrees(theta1):.3f} deg")
        return q

    def _assemble_overcentre(self, target, q, tol, max_iter, jacobian=None):
        # walk theta_ov to the target in steps of at most 10 deg: each solve starts close
        start = self.overcentre_angle(q)
        n = max(1, int(math.ceil(abs(target - start) / math.radians(10.0))))
        grad = -self.overcentre_gradient()
        for i in range(1, n + 1):
            t = start + (target - start) * i / n
            extra = {} if jacobian is None or i < n else {"jacobian": jacobian}     # at the target
            q = self._newton_closure(q, grad, self.theta_ov_ref - t, self._knee_q, tol, max_iter,
                                     what=f"theta_ov = {math.degrees(t):.3f} deg", **extra)
        return q

    def _newton_closure(self, q, row, value, idx, tol, max_iter, what, jacobian=None):
        """Newton on c(q) = 0 with q[idx] = value held (``row``: its unit row), on the closure
        points of the batch only; ``jacobian`` (nc x nq): filled with dc/dq at the q returned."""
        m, d = self.model, self.data
        nc, M, y0 = self.nc, self._M_closure_points, self._y_points.start
        q = q.copy()
        q[idx] = value
        A = np.empty((nc + 1, self.nq))        # [Jc; row]: the held coordinate does not move
        A[nc] = row
        rhs = np.zeros(nc + 1)
        c = np.empty(nc)
        err = math.nan
        for _ in range(max_iter):
            pin.computeJointJacobians(m, d, q)
            Y = M @ self._placements()
            P1 = Y[y0:].reshape(-1, 4)
            Jp = self._points_jacobian(P1)
            self._closure_rows(Y, P1[0::2, :3] - P1[1::2, :3], Jp[0::2] - Jp[1::2], c, A[:nc])
            err = math.sqrt(float(c @ c))
            if err < tol:
                if jacobian is not None:
                    jacobian[:] = A[:nc]
                return q
            np.negative(c, out=rhs[:nc])
            # LAPACK's dgesv, as np.linalg.solve calls it, without numpy's ~3 us of wrapping
            _, _, dq, info = _dgesv(A, rhs)
            if info != 0:                       # singular
                dq = np.linalg.lstsq(A, rhs, rcond=None)[0]
            # damp large steps: a Newton step of more than ~0.3 rad has left the local model
            s = float(np.abs(dq).max())
            if s > 0.3:
                dq *= 0.3 / s
            q += dq
            if not np.all(np.isfinite(q)):
                break
        raise AssemblyError(f"the loops do not close at {what}: closure error {err:.3g} m after "
                            f"{max_iter} Newton steps (does the geometry reach this state?)")
