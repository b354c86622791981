"""Points fixed on the mechanism's links, and their kinematics in batch, for the exact model.

``BodyPoint`` (a point on a link), ``Closure`` (a ``<loop_joint>``) and the force elements' end
pairs describe where the equations act; ``BatchedPoints`` (a mixin of ``Gear``) sets up, once,
the constant maps that give every such point's world position, attachment direction and Jacobian
from one Pinocchio pass, and reads the joint placements out of ``Data`` without copies.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .description import TwoPointElement


#: [v]x as a linear map of v: (v @ CROSS_MATRIX).reshape(3, 3) @ w = v x w.  One matrix product
#: gives the cross-product matrices of a whole stack of vectors.
CROSS_MATRIX = np.zeros((3, 9))
CROSS_MATRIX[2, 1], CROSS_MATRIX[1, 2] = -1.0, 1.0
CROSS_MATRIX[2, 3], CROSS_MATRIX[0, 5] = 1.0, -1.0
CROSS_MATRIX[1, 6], CROSS_MATRIX[0, 7] = -1.0, 1.0

#: [I | -[p]x] (3 x 6, flattened) = (p, 1) @ POINT_VELOCITY: maps a joint's world-frame Jacobian
#: column (v; w) to the velocity v + w x p of the point p
POINT_VELOCITY = np.zeros((4, 18))
for _a in range(3):
    POINT_VELOCITY[3, 7 * _a] = 1.0
    POINT_VELOCITY[:3, 6 * _a + 3: 6 * _a + 6] = -CROSS_MATRIX[:, 3 * _a: 3 * _a + 3]


def cross_matrix(v: np.ndarray) -> np.ndarray:
    """[v]x for a 3-vector (3 x 3) or for a stack of them (n, 3) -> (n, 3, 3)."""
    return (v @ CROSS_MATRIX).reshape(v.shape[:-1] + (3, 3))


def kinematic_hessian(h) -> np.ndarray:
    """A kinematic Hessian as Pinocchio's ``get*KinematicHessian`` returns it, read right: it hands
    back Eigen column-major data labelled C-contiguous (PINOCCHIO-NOTES 3)."""
    h = np.asarray(h)
    return h.reshape(-1).reshape(h.shape, order="F")


@dataclass(frozen=True)
class BodyPoint:
    """A point (or frame) fixed on a link: its Pinocchio joint and its placement w.r.t. that
    joint (links merged through fixed joints are offset from their joint)."""
    joint: int          # Pinocchio joint id
    body: pin.SE3       # point frame w.r.t. the joint
    # body's rotation and origin as numpy arrays, read once (Pinocchio's accessors copy; the
    # batch's offsets read them for every new geometry)
    rotation: np.ndarray = field(default=None, compare=False, repr=False)
    translation: np.ndarray = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.rotation is None:
            object.__setattr__(self, "rotation", self.body.rotation)
        if self.translation is None:
            object.__setattr__(self, "translation", self.body.translation)

    def __reduce__(self):
        return BodyPoint, (self.joint, self.body)          # the arrays read again, not pickled


#: the largest out-of-plane component (m) a planar closure may drop at a solution.  Its two kept
#: equations say nothing about the third component, so a geometry that is no longer planar
#: would still "close"; every solution the model returns is checked against this.  The bundled
#: gear's Table 1 data hold it to the last digit they give (0.1 mm): its H (4 decimals) lies
#: 2.7e-5 m off the plane OAB, and the dropped component grows with the strut angle, 2.9e-8 m
#: down-locked, 1.7e-5 m at theta_ov = +-150 deg, 2.1e-5 m at theta1 = 60 deg (the up-lock),
#: 5.6e-5 m at theta1 = 143 deg (the end of the reachable range).  A 1 mm move of one joint
#: origin out of the plane opens 1.5e-4 m (the side-stay knee) to 9e-4 m (the lock joint).
PLANAR_GAP_TOL = 1e-4


@dataclass(frozen=True)
class Closure:
    """One ``<loop_joint>``: the point ``end1`` on ``link1`` coincides with ``end2`` on ``link2``.

    ``rows`` are its equations in ``F``'s closure block.  A spatial closure keeps all three
    world components of end1 - end2; a planar one (``redundant_axis_of``: the revolute joint
    whose axis is normal to the loop's plane) keeps the two components along ``basis`` (3 x 2,
    in that joint's frame), its third being implied by the rest of the mechanism as long as the
    geometry is planar: ``Gear`` checks that it stays below ``PLANAR_GAP_TOL`` at every solution
    it returns."""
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
class ElementEnds:
    """A spring or actuator of the description with its two ends as points on the model's bodies
    (``ends[i]`` on the link of ``elem.ends[i]``; the attachment distance is applied on top)."""
    elem: TwoPointElement
    ends: tuple[BodyPoint, BodyPoint]
    sign: float         # actuators: +1 push, -1 pull


class BatchedPoints:
    """Mixin of ``Gear``: the constants of the batched point kinematics (``_init_batch``) and the
    views of ``data.oMi`` every evaluation reads (``_placements``)."""

    def _init_batch(self) -> None:
        """Everything about the evaluation's points that does not change with (x, p), once.

        The points come in pairs, pair i being points 2i and 2i + 1, so that one subtraction
        gives every closure gap and element vector: the ends (end1, end2) of each closure; for
        each planar closure a virtual pair (see below); the ends (a, b) of each spring and
        actuator, springs first.  Each point is fixed on one joint's body; in that joint's frame
        it sits at c0 + s c1, s its attachment distance (a parameter or a constant; s = 0 and
        c1 = 0 for a closure end).

        A planar closure's rows are W^T d, d = end1 - end2, with W = R_b basis turning with its
        basis joint b; their Jacobian is W^T (Jd + d x omega_b), and Jd + d x omega_b = Jd +
        J(end2 on b) - J(end1 on b), "end on b" meaning the point at that end's place but moved
        by b's joints: the virtual pair (end2 on b, end1 on b).

        The attachment distances that are parameters enter the second derivatives as extra
        coordinates after q (``_evaluate``): ``nqe = nq + (their number)`` columns."""
        m = self.model
        nv = m.nv
        self._n_par = n_par = len(self.param_names)
        consts = [0.0]                         # the file's constants, after p in ``pext``

        def source(ref) -> int:
            """Index of a ValueRef's value in pext = (p, constants)."""
            if ref is None:
                return n_par                   # the constant 0
            if ref.parameter is not None:
                return self._pidx[ref.parameter]
            consts.append(float(ref.constant))
            return n_par + len(consts) - 1

        planar = [cl for cl in self.closures if cl.basis is not None]
        elements = self._springs + self._actuators
        points = self._batch_points()
        self._n_closure_points = ncp = 2 * len(self.closures) + 2 * len(planar)
        n, ncl, npl, ne = len(points), len(self.closures), len(planar), len(elements)
        npair = n // 2
        att = [(ncp + 2 * e + i, self._pidx[a.distance.parameter]) for e, tp in enumerate(elements)
               for i, a in enumerate(tp.elem.ends) if a.distance.parameter is not None]
        nqe = nv + len(att)

        def support(joint: int) -> np.ndarray:
            s = np.zeros(nqe)                  # 1 where q_i moves the body of ``joint``
            for j in m.supports[joint][1:]:
                s[m.joints[j].idx_v] = 1.0
            return s

        # World quantities as one linear map of X = every data.oMi, rotation column-major then
        # origin (12 numbers per joint, ``_placements``): Y = M @ X holds, in this order, each
        # planar closure's W^T (6), then per point (R c0 + t, 1) (4n), then per point (R c1, 0)
        # (4n).  The 1 is X[0], the universe's R[0, 0] (its placement is the identity).
        M = np.zeros((6 * npl + 8 * n, 12 * m.njoints))
        for r, cl in enumerate(planar):
            j = 12 * cl.basis_joint
            for col in range(2):
                for a in range(3):
                    M[6 * r + 3 * col + a, j + a: j + 9: 3] = cl.basis[:, col]
        base = 6 * npl
        src = np.full(n, n_par, dtype=np.intp)
        for k, (bp, at, _) in enumerate(points):
            if at is not None:
                src[k] = source(at.distance)
            j = 12 * bp.joint
            for a in range(3):
                M[base + 4 * k + a, j + 9 + a] = 1.0
            M[base + 4 * k + 3, 0] = 1.0
        # where each point's c0 and c1 go: row (point k, component a), column (its joint, R's
        # column b: X[12 j + 3 b + a] = R[a, b]), to be filled with c[k, b]
        k_, a_, b_ = np.meshgrid(np.arange(n), np.arange(3), np.arange(3), indexing="ij")
        cols = 12 * np.array([bp.joint for bp, _, _ in points], dtype=np.intp)[:, None, None] + 3 * b_ + a_
        self._pt_offset_index = (base + 4 * k_ + a_, base + 4 * n + 4 * k_ + a_, cols)
        self._n_closure_rows = base + 4 * ncp
        self._M_points = M
        self._set_point_offsets(points)
        self._y_points = slice(base, base + 4 * n)
        self._y_dirs = slice(base + 4 * n, base + 8 * n)
        self._pt_src4 = np.repeat(src, 4)
        S = np.array([support(j) for _, _, j in points]).reshape(n, nqe)
        self._pt_support_rows = np.repeat(S[:, :nv], 3, axis=0)

        # closures: (rows, pair, slice of W^T in Y or None, virtual pair or None)
        batch, planar_batch, info_support = [], [], []
        for i, cl in enumerate(self.closures):
            if cl.basis is None:
                batch.append((cl.rows, i, None, None))
                info_support.append(None)
            else:
                r = len(planar_batch)
                Sb = support(cl.basis_joint)
                batch.append((cl.rows, i, slice(6 * r, 6 * r + 6), ncl + r))
                planar_batch.append((cl.rows, i, slice(6 * r, 6 * r + 6), Sb))
                info_support.append(Sb[:nv])
        self._closure_batch, self._planar_batch = tuple(batch), tuple(planar_batch)
        self._closure_info_support = tuple(info_support)
        # second derivatives: every point (the virtual ones with weight 0), then one
        # pseudo-point per planar closure (its turning basis, see _evaluate)
        self._hess_support3 = np.concatenate([S] + [pb[3][None] for pb in planar_batch])[:, None, :]
        # their weights w = _w_map @ (force in F on end 1 / a of each pair, planar gaps d)
        self._w_map = np.zeros((n + npl, npair + npl))
        for r in range(npair):
            self._w_map[2 * r, r], self._w_map[2 * r + 1, r] = 1.0, -1.0
        for r in range(npl):
            self._w_map[n + r, npair + r] = -1.0
        # a symmetric nq x nq matrix from the upper triangle of G (nqe x nqe):
        # K[i, j] = G[min(i, j), max(i, j)]
        i_, j_ = np.meshgrid(np.arange(nv), np.arange(nv), indexing="ij")
        self._sym_index = np.minimum(i_, j_) * nqe + np.maximum(i_, j_)

        # force elements, as one stack: generalized force phi(l) dl/dq with
        # phi = k (l - l0) for a spring, -s F for an actuator (then k = l0 = 0)
        self._el_pairs = slice(ncl + npl, ncl + npl + ne)
        zero = [n_par] * len(self._actuators)
        self._el_k = np.array([source(tp.elem.stiffness) for tp in self._springs] + zero, dtype=np.intp)
        self._el_l0 = np.array([source(tp.elem.free_length) for tp in self._springs] + zero, dtype=np.intp)
        self._el_f = np.array([n_par] * len(self._springs) + [source(tp.elem.force) for tp in self._actuators],
                              dtype=np.intp)
        self._el_sign = np.array([1.0] * len(self._springs) + [tp.sign for tp in self._actuators])
        self._el_names = tuple(tp.elem.name for tp in elements)

        # dF/dp columns proportional to an element's dl/dq: stiffness (l - l0), free length (-k),
        # force (-s); kind i picks from the stack (l - l0, -k, -s), each of length ne
        con = [(kind * ne + e, e, self._pidx[ref.parameter]) for e, tp in enumerate(elements)
               for kind, ref in enumerate((tp.elem.stiffness, tp.elem.free_length, tp.elem.force))
               if ref is not None and ref.parameter is not None]
        self._con_pick = np.array([c[0] for c in con], dtype=np.intp)
        self._con_elem = np.array([c[1] for c in con], dtype=np.intp)
        self._con_onehot = np.zeros((len(con), n_par))
        for r, c in enumerate(con):
            self._con_onehot[r, c[2]] = 1.0
        # attachment distances as coordinates q_{nq + r}: their point, t's place in Y, parameter
        self._att_pt = np.array([a[0] for a in att], dtype=np.intp)
        self._att_cols = nv + np.arange(len(att))
        self._att_t_index = np.array([self._y_dirs.start + 4 * a[0] + c for a in att for c in range(3)],
                                     dtype=np.intp)
        self._att_onehot = np.zeros((len(att), n_par))
        for r, a in enumerate(att):
            self._att_onehot[r, a[1]] = 1.0

        self._moment_rows = tuple((qi, source(ref)) for qi, ref in self._moments)
        Jp0 = np.zeros((self.nx, n_par))       # the moments' dF/dp: constant
        for qi, ref in self._moments:
            if ref.parameter:
                Jp0[qi, self._pidx[ref.parameter]] += -1.0
        self._Jp_moments = Jp0
        self._pext = np.zeros(n_par + len(consts))
        self._pext[n_par:] = consts
        self._bind_views()

    def _batch_points(self) -> list:
        """The evaluation's points in batch order (see ``_init_batch``): (body point, attachment
        or None, the joint whose support moves it)."""
        planar = [cl for cl in self.closures if cl.basis is not None]
        points = [(end, None, end.joint) for cl in self.closures for end in (cl.end1, cl.end2)]
        points += [(end, None, cl.basis_joint) for cl in planar for end in (cl.end2, cl.end1)]
        points += [(end, att, end.joint) for tp in self._springs + self._actuators
                   for end, att in zip(tp.ends, tp.elem.ends)]
        return points

    def _set_point_offsets(self, points: list) -> None:
        """Write each point's place in its joint's frame, c0 + s c1, into ``_M_points`` (and the
        closures' rows into ``_M_closure_points``): the part of the batch a geometry moves."""
        C0, C1 = np.empty((len(points), 3)), np.zeros((len(points), 3))
        for k, (bp, at, _) in enumerate(points):
            Rb, tb = bp.rotation, bp.translation
            C0[k] = tb if at is None else tb + Rb @ at.origin
            if at is not None:
                C1[k] = Rb @ at.direction
        rows0, rows1, cols = self._pt_offset_index
        M = self._M_points
        M[rows0, cols] = C0[:, None, :]
        M[rows1, cols] = C1[:, None, :]
        self._M_closure_points = M[: self._n_closure_rows].copy()     # the closures' rows, for Newton

    def _bind_views(self, layout_checked: bool = False) -> None:
        """Numpy views of ``self.data``'s joint placements, read by every evaluation.

        ``data.oMi`` is one contiguous array of SE3 (the 3 x 3 rotation column-major, then the
        origin: 12 doubles each), and numpy views into Data are live (PINOCCHIO-NOTES 3).  One
        view over all of it replaces ~0.7 us of binding calls per joint and evaluation.  The
        layout is checked here against Pinocchio's own accessors; should a Pinocchio build lay
        it out otherwise, ``_placements`` copies the placements joint by joint (slower, same
        numbers).  ``layout_checked``: the Data is of a copy of a model whose layout was checked
        (a geometric variant, ``mlg_pin.model.variant``): one view, no check."""
        d, m = self.data, self.model
        self._views_of = d                     # also keeps the Data the views point into alive
        if layout_checked:                     # a Data of a model copy: laid out as its original's
            self._R_views = self._t_views = None
            self._X_view = np.lib.stride_tricks.as_strided(d.oMi[0].rotation, shape=(12 * m.njoints,),
                                                           strides=(8,), writeable=False)
            return
        self._R_views = [d.oMi[j].rotation for j in range(m.njoints)]
        self._t_views = [d.oMi[j].translation for j in range(m.njoints)]
        self._X_view = None
        # joint j's rotation (column-major: strides 8, 24 bytes) at 96 j, its origin at 96 j + 72
        addr = self._R_views[0].__array_interface__["data"][0]
        if all(self._R_views[j].__array_interface__["data"][0] == addr + 96 * j and
               self._t_views[j].__array_interface__["data"][0] == addr + 96 * j + 72 and
               self._R_views[j].strides == (8, 24) and self._t_views[j].strides == (8,)
               for j in range(m.njoints)):
            view = np.lib.stride_tricks.as_strided(self._R_views[0], shape=(12 * m.njoints,), strides=(8,),
                                                   writeable=False)
            if np.array_equal(view, self._placements_copied()):
                self._X_view = view
        if self._placements()[0] != 1.0:      # the points' homogeneous 1 (see _init_batch)
            raise RuntimeError("Pinocchio's universe placement is not the identity")

    # numpy views into a Data do not survive a copy of it: a deep-copied or pickled Gear binds
    # them afresh to a Data of its own (a workspace: made anew, not carried), and carries no
    # family of variants (``NamedParameters.at``: up to 64 gears; it makes its own on demand).
    # A shallow copy (``copy.copy``) shares the Data, the views and the family.
    _VIEWS = ("_views_of", "_R_views", "_t_views", "_X_view")
    _NOT_PICKLED = _VIEWS + ("data", "_family")

    def __copy__(self):
        m = object.__new__(type(self))
        m.__dict__.update(self.__dict__)
        return m

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in self._NOT_PICKLED}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.data = self.model.createData()
        self._family = None
        self._bind_views()

    def _placements_copied(self) -> np.ndarray:
        R = np.array(self._R_views)
        return np.concatenate([R.transpose(0, 2, 1).reshape(-1, 9), np.array(self._t_views)], axis=1).ravel()

    def _placements(self) -> np.ndarray:
        """X: every joint's world placement, rotation column-major then origin (12 per joint);
        the kinematics of ``self.data`` must be current."""
        if self.data is not self._views_of:       # the Gear was given a new Data
            self._bind_views()
        return self._placements_copied() if self._X_view is None else self._X_view
