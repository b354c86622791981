"""The branch page's data: per branch point the pose of every scene node (Pinocchio's forward
kinematics of that point, at its own geometry ``gear.at(p)``), the loads, the spring tensions
(the model's own law, ``model.reactions.spring_tensions``) and the stop reaction, as base64
arrays the page only looks up (``branch_payload``)."""
from __future__ import annotations

import base64

import numpy as np
import pinocchio as pin

from ..model import statics
from ..model.paper_model import PaperModel
from ..model.reactions import spring_tensions
from ..units import DISPLAY
from .scene import rotation_x_to


def _b64(a, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


class NodePoser:
    """Node path -> pose for a configuration of the gear (or of ``gear.at(p)``, same nodes): the
    visual nodes and element tubes of a ``scene.GearScene``, in the order the page reads them
    (``paths``, ``scales``, ``elements``)."""

    def __init__(self, scene):
        self.scene = scene
        vis = scene.vis
        self.names = [go.name for go in vis.visual_model.geometryObjects]
        self.paths = [vis.getViewerNodeName(go, pin.GeometryType.VISUAL) for go in vis.visual_model.geometryObjects]
        self.scales = [list(map(float, go.meshScale)) for go in vis.visual_model.geometryObjects]
        self.elements = list(scene.elements)
        self._models = {id(scene.gear): (scene.gear, vis.model, vis.data, vis.visual_model, vis.visual_data)}

    def _vis(self, g):
        m = self._models.get(id(g))
        if m is None:
            vm = pin.buildGeomFromUrdfString(g.model, g.description.xml, pin.GeometryType.VISUAL)
            m = self._models[id(g)] = (g, g.model, g.model.createData(), vm, pin.GeometryData(vm))
        return m

    def width(self) -> int:
        return 7 * len(self.paths) + 8 * len(self.elements)

    def pose(self, g, q, p) -> np.ndarray:
        """Per visual node position and quaternion (x, y, z, w); per element its first end, the
        rotation taking x onto the element and its length (the scale along x)."""
        _, model, data, vm, vd = self._vis(g)
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, vm, vd)
        out = np.empty(self.width())
        k = 0
        for name in self.names:
            M = vd.oMg[vm.getGeometryId(name)]
            out[k:k + 3] = M.translation
            out[k + 3:k + 7] = pin.Quaternion(M.rotation).coeffs()
            k += 7
        ends = g.element_points(q, p)
        for name in self.elements:
            a, b = ends[name]
            d = np.asarray(b) - np.asarray(a)
            length = float(np.linalg.norm(d))
            R = rotation_x_to(d / length) if length > 1e-12 else np.eye(3)
            out[k:k + 3] = a
            out[k + 3:k + 7] = pin.Quaternion(R).coeffs()
            out[k + 7] = max(length, 1e-9)
            k += 8
        return out


def _full_params(gear, br) -> np.ndarray:
    """Every row of the branch as the gear's whole parameter vector (files of an older gear
    lack parameters added since: they keep the file's values)."""
    base = gear.parameter_vector()
    P = np.tile(base, (len(br), 1))
    for j, n in enumerate(br.param_names):
        if n in gear.param_names:
            P[:, gear.param_index(n)] = br.p[:, j]
    return P


def paper_configurations(gear, br, P=None) -> tuple[np.ndarray, list[int]]:
    """A branch of the paper model on the 3-D gear: (the tree joint angles, the rows they are
    of), the gear assembled at the over-centre angle of each point's state, for the rows where it
    can be.  The paper's planar equations reach states the 3-D gear does not take (the bundled
    gear's 0 kN case of the paper model runs to theta_ov = 153 deg, past where its loops close)."""
    from ..errors import GearError
    P = _full_params(gear, br) if P is None else P
    paper = PaperModel(gear.description)
    qs, rows, seed = [], [], None
    for k, (x, p_own, p) in enumerate(zip(br.x, np.asarray(br.p, float), P)):
        try:
            q = gear.at(p).assemble(theta_ov=float(paper.at(p_own).overcentre_angle(x)), seed=seed)
        except GearError:
            seed = None
            continue
        seed = q
        qs.append(q)
        rows.append(k)
    return np.array(qs).reshape(len(qs), gear.nq), rows


def _configurations(gear, v, br, P) -> np.ndarray:
    """The tree joint angles of every point: the view's own (``BranchView.configurations``), the
    state's for the exact model, else (a branch of the paper model, which
    ``branch_files.check_branch_on_gear`` let through) ``paper_configurations``, every row."""
    if v.configurations is not None:
        return np.asarray(v.configurations, float)
    if br.x.shape[1] == gear.nx:
        return np.asarray(br.x[:, : gear.nq], float)
    Q, rows = paper_configurations(gear, br, P)
    if len(rows) < len(br):
        from ..errors import GearError
        miss = sorted(set(range(len(br))) - set(rows))
        raise GearError(f"{v.id}: a branch of the paper model with {len(miss)} of its {len(br)} points "
                        f"(the first: point {miss[0]}) where the 3-D gear's loops do not close")
    return Q


def _unit_of(gear, br, name):
    """(factor, unit) the diagram shows a branch's parameter in: kN*m, kN, deg, or its SI unit."""
    r = gear.roles
    if name == r.retraction_moment.name:
        return DISPLAY["N*m"][1], "kN·m"
    if name == r.unlock_force.name:
        return DISPLAY["N"][1], "kN"
    u = (getattr(br, "units", {}) or {}).get(name, "")
    if u == "rad" or name.endswith("angle"):
        return DISPLAY["rad"][1], "deg"
    return 1.0, u or "SI"


def branch_payload(gear, views, poser: NodePoser) -> list[dict]:
    """The page's data: per branch its numbers (SI, float64) and node poses (float32, ``poser``:
    a ``NodePoser`` of the page's scene), base64."""
    r = gear.roles
    stop = statics.stop_angle(gear, gear.parameter_vector()) if r.stop_angle.present else None
    out = []
    for v in views:
        br = v.branch
        if br is not None:
            P = _full_params(gear, br)
            Q = _configurations(gear, v, br, P)
            stab = None if br.stability is None else np.asarray(br.stability, float)
            special = [dict(label=sp.label, index=int(sp.index), name=sp.name) for sp in br.special_points]
            param = str(br.param) if br.kind != "folds" else r.retraction_moment.name
            kind = br.kind
        else:
            P, Q = v.table["p"], v.table["q"]
            stab, special, param, kind = None, [], r.retraction_moment.name, "stop"
        n = len(Q)
        poses = np.empty((n, poser.width()))
        th, t1 = np.empty(n), np.empty(n)
        springs = [e.name for e in gear.description.springs]
        tension = {s: np.empty(n) for s in springs}
        for i in range(n):
            g = gear.at(P[i])
            poses[i] = poser.pose(g, Q[i], P[i])
            th[i], t1[i] = g.overcentre_angle(Q[i]), g.retraction_angle(Q[i])
            for s, val in spring_tensions(g, Q[i], P[i]).items():
                tension[s][i] = val
        if br is None:
            react = np.asarray(v.table["stop_reaction"], float)
        else:
            # off the stop the stop carries nothing; past it the state is not one the stop allows
            react = np.where(th >= stop - 1e-9, 0.0, np.nan) if stop is not None else np.zeros(n)
        pi = gear.param_index(param) if param in gear.param_names else None
        scale, unit = _unit_of(gear, br, param)
        # every branch of equilibria runs the same way on the page (slider, play, arrow keys):
        # theta_ov increasing, from down-locked towards over-centre; its points keep their indices
        backwards = bool(kind == "equilibria" and n > 1 and th[-1] < th[0])
        d = dict(id=v.id, label=v.label, group=v.group, region=v.region, kind=kind, parameter=param,
                 reversed=backwards,
                 parameter_scale=scale, parameter_unit=unit, n=n, special=special,
                 jumps=[[float(a), float(b), float(c)] for a, b, c in v.jumps],
                 unlock_force_N=float(P[0, r.unlock_force.index]) if r.unlock_force.present else 0.0,
                 data=dict(M=_b64(P[:, r.retraction_moment.index], "<f8"),
                           F=_b64(P[:, r.unlock_force.index] if r.unlock_force.present else np.zeros(n), "<f8"),
                           theta_ov=_b64(th, "<f8"), theta1=_b64(t1, "<f8"),
                           param=_b64(P[:, pi] if pi is not None else np.zeros(n), "<f8"),
                           stability=_b64(stab if stab is not None else np.full(n, np.nan), "<f8"),
                           stop_reaction=_b64(react, "<f8"),
                           tension={s: _b64(tension[s], "<f8") for s in springs},
                           poses=_b64(poses, "<f4")))
        out.append(d)
    return out
