"""The gear in a meshcat scene, through Pinocchio's ``MeshcatVisualizer``.

Scene (meshcat paths under ``/meshcat``)::

    gear                        root: paper frame turned 180 deg about X (Z down -> screen down),
                                shifted so that the centre of the animation sits at the origin
    gear/visuals/<link>/<geom>  the URDF visuals, one node per link, one per geometry
    gear/elements/<name>        the spring and actuators: unit tubes (x from 0 to 1) placed per frame

The same layout serves the static page (``page``) and the live viewer (``live``).
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..model.reactions import configuration_report
from ..units import DISPLAY
from .frames import SNAP_LABEL, ViewerFrame

#: a snap is drawn as a transition this short (in frames): no visible interpolation across it
SNAP_TRANSITION_FRAMES = 1e-3

SPRING_COLOUR = 0x1FA830      # green
ACTUATOR_COLOUR = 0xD62728    # red
#: tube radii (m) of the spring and the actuator: visible at the scale of the whole gear
SPRING_RADIUS = 0.012
ACTUATOR_RADIUS = 0.018
ROOT = "gear"


def format_value(v: float) -> str:
    """How the overlay prints a number: two decimals, no negative zero."""
    s = f"{v:.2f}"
    return "0.00" if s == "-0.00" else s


def frame_text(gear, fr: ViewerFrame) -> dict:
    """What the overlay of a frame shows, as text (``format_value``; "n/a" for a non-finite
    load): theta1 and theta_ov in deg, the retraction moment in kN*m, the unlock force in kN, the
    label (``SNAP_LABEL`` for an unlabelled snap) and whether the frame is a snap.  The static
    page, the branch page's cycle and the live viewer's panel all print these."""
    q = np.asarray(fr.q, float)[: gear.nq]
    label = fr.label or (SNAP_LABEL if fr.snap else "")

    def fmt(v, scale=1.0):
        return "n/a" if not math.isfinite(v) else format_value(v * scale)

    deg, kNm, kN = DISPLAY["rad"][1], DISPLAY["N*m"][1], DISPLAY["N"][1]
    return dict(theta1=fmt(gear.retraction_angle(q), deg), theta_ov=fmt(gear.overcentre_angle(q), deg),
                retraction_moment=fmt(fr.retraction_moment_Nm, kNm), unlock_force=fmt(fr.unlock_force_N, kN),
                label=label, snap=bool(fr.snap))


def text_line(t: dict) -> str:
    """A frame's overlay text (``frame_text``) as one line, for the live viewer's echo."""
    return (f"theta1 = {t['theta1']} deg   theta_ov = {t['theta_ov']} deg   "
            f"M_act = {t['retraction_moment']} kN*m   F_u = {t['unlock_force']} kN"
            + (f"   [{t['label']}]" if t["label"] else ""))


def _segment_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Homogeneous matrix taking the unit segment (0,0,0)-(1,0,0) to a-b: rotation x -> b-a,
    scale |b-a| along x (returned as rotation R, scale s and translation a in one matrix)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    T = np.eye(4)
    T[:3, 3] = a
    if length < 1e-12:
        T[:3, :3] *= 1e-9
        return T
    T[:3, :3] = rotation_x_to(d / length) @ np.diag([length, 1.0, 1.0])
    return T


def rotation_x_to(u: np.ndarray) -> np.ndarray:
    """The rotation matrix turning the x axis onto the unit vector ``u`` (the shortest turn;
    a half turn about z for u = -x): how an element's unit tube is laid along the element."""
    # Rodrigues' formula I + K + K^2 / (1 + c) for the axis v = x cross u = (0, -uz, uy), written
    # out (the page's build calls it for every element at every point: np.cross and the matrix
    # products were a quarter of the build)
    c, uy, uz = float(u[0]), float(u[1]), float(u[2])
    if math.hypot(uy, uz) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([-1.0, -1.0, 1.0])
    w = 1.0 / (1.0 + c)
    return np.array([[c, -uy, -uz],
                     [uy, 1.0 - uy * uy * w, -uy * uz * w],
                     [uz, -uy * uz * w, 1.0 - uz * uz * w]])


def _UnitTube(radius):
    """A cylinder of the given radius from (0,0,0) to (1,0,0): the element node's matrix
    (``_segment_matrix``: rotation and a scale along x only) stretches it between the element's
    ends without changing its radius."""
    import meshcat.geometry as mg

    class UnitTube(mg.Cylinder):
        def intrinsic_transform(self):
            # three.js's cylinder runs along +Y centred at 0: turn Y onto X, shift half a length
            T = np.array([[0.0, -1.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                          [0.0, 0.0, 0.0, 1.0]])
            return T.T            # meshcat flattens it row by row; three.js reads column-major

    t = UnitTube(1.0, radius)
    t.radialSegments = 16
    return t


def _plane_geometry_class():
    import meshcat.geometry as mg

    class PlaneGeometry(mg.Geometry):
        """three.js PlaneGeometry (XY plane, normal +Z): meshcat 0.3.2 has no Plane."""

        def __init__(self, width, height):
            super().__init__()
            self.width, self.height = float(width), float(height)

        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width,
                    "height": self.height, "widthSegments": 1, "heightSegments": 1}

    return PlaneGeometry


def plane_geometry(width, height):
    """A meshcat geometry of a width x height (m) plane in XY (three.js PlaneGeometry): the live
    viewer's text panel."""
    return _plane_geometry_class()(width, height)


class GearScene:
    """The gear in one meshcat Visualizer (a live one or a recording window): visuals by link,
    element tubes, root and camera.  Shared by the static pages (``page``, ``branch_page``) and
    the live viewer (``live``)."""

    def __init__(self, gear, viewer, p=None):
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer

        self.gear = gear
        self.p = gear.parameter_vector() if p is None else np.asarray(p, float)
        self.visual_model = pin.buildGeomFromUrdfString(gear.model, gear.description.xml,
                                                        pin.GeometryType.VISUAL)
        model = gear.model
        link_of = {go.name: model.frames[go.parentFrame].name for go in self.visual_model.geometryObjects}

        class GearVisualizer(MeshcatVisualizer):
            # one node per link: gear/visuals/<link>/<geometry>
            def getViewerNodeName(self, geometry_object, geometry_type):
                group = (self.viewerVisualGroupName if geometry_type is pin.GeometryType.VISUAL
                         else self.viewerCollisionGroupName)
                return f"{group}/{link_of[geometry_object.name]}/{geometry_object.name}"

        # no collision model: the pages show the visuals only (a hidden copy of every object was
        # sent and built in the browser)
        self.vis = GearVisualizer(model, None, self.visual_model)
        self.vis.initViewer(viewer=viewer, open=False)
        self.vis.loadViewerModel(rootNodeName=ROOT)
        self.viewer = self.vis.viewer
        self.links = sorted(set(link_of.values()))
        self.half = np.array([1.0, 1.0, 2.0])
        self.cam_dir = np.array([0.80, 0.50, 0.33]) / np.linalg.norm([0.80, 0.50, 0.33])
        self.panel_size = (1.6, 0.8)
        self.elements = list(gear.element_points(np.zeros(gear.nq), self.p))
        actuator_names = {e.name for e in gear.description.actuators}
        for name in self.elements:
            # a tube, not a line: WebGL draws every line 1 px wide whatever its linewidth
            act = name in actuator_names
            self.viewer[f"{ROOT}/elements/{name}"].set_object(
                mg.Mesh(_UnitTube(ACTUATOR_RADIUS if act else SPRING_RADIUS),
                        mg.MeshLambertMaterial(color=ACTUATOR_COLOUR if act else SPRING_COLOUR)))

    # --- geometry per configuration
    def placements(self, q) -> dict[str, np.ndarray]:
        """Node path -> homogeneous matrix (paper frame, under the root) for configuration q."""
        vis, gear = self.vis, self.gear
        q = np.asarray(q, float)[: gear.nq]
        pin.forwardKinematics(vis.model, vis.data, q)
        pin.updateGeometryPlacements(vis.model, vis.data, vis.visual_model, vis.visual_data)
        out = {}
        for i, go in enumerate(vis.visual_model.geometryObjects):
            T = vis.visual_data.oMg[i].homogeneous.copy()
            T[:3, :3] = T[:3, :3] @ np.diag(np.asarray(go.meshScale, float))
            out[vis.getViewerNodeName(go, pin.GeometryType.VISUAL)] = T
        for name, (a, b) in gear.element_points(q, self.p).items():
            out[f"{ROOT}/elements/{name}"] = _segment_matrix(a, b)
        return out

    def points(self, q) -> np.ndarray:
        """Points spanning the gear at q (joints, closure and element ends, visual centres and
        the wheel's rim), paper frame."""
        rep = configuration_report(self.gear, q, self.p)
        pts = list(rep["points"].values())
        vis = self.vis
        for i, go in enumerate(vis.visual_model.geometryObjects):
            M = vis.visual_data.oMg[i]
            g = go.geometry
            r = float(getattr(g, "radius", 0.0))
            h = float(getattr(g, "halfLength", 0.0))
            pts.append(M.translation.copy())
            for s in (-1.0, 1.0):
                pts.append(M.act(np.array([0.0, 0.0, s * h])))
                pts.append(M.act(np.array([0.0, s * r, 0.0])))
                pts.append(M.act(np.array([s * r, 0.0, 0.0])))
        return np.array(pts)

    # --- root, ground, camera
    def frame_scene(self, qs, distance_factor: float = 1.0) -> None:
        """Turn the paper frame (Z down) so the gear hangs down, centre the view on the frames,
        put the grid under the wheel and aim the camera at the whole gear."""
        R = np.diag([1.0, -1.0, -1.0])           # 180 deg about X: paper +Z (down) -> screen -Z
        pts = np.vstack([self.points(q) for q in qs]) @ R.T
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre = 0.5 * (lo + hi)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = -centre
        self.viewer[ROOT].set_transform(T)
        G = np.eye(4)
        G[2, 3] = lo[2] - centre[2]              # ground at the lowest point of the gear
        self.viewer["/Grid"].set_transform(G)
        self.viewer["/Axes"].set_property("visible", False)
        half = 0.5 * (hi - lo)
        # the vertical field of view is 75 deg; keep the taller of height and width in view
        radius = max(float(half[2]), float(np.hypot(half[0], half[1])) * 0.8, 0.5)
        dist = 1.05 * radius / math.tan(math.radians(37.5)) + 0.6 * float(np.max(half))
        self.half = half
        pos = distance_factor * dist * self.cam_dir          # front-right, a little above
        # meshcat 0.3.2: pin's setCameraPosition is broken (no set_cam_pos); the camera object
        # sits in a Y-up "rotated" group, so a Z-up point (x, y, z) is given as (x, z, -y)
        self.viewer["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(pos[0]), float(pos[2]), float(-pos[1])])

    def panel_pose(self) -> np.ndarray:
        """Pose of the live viewer's text panel: facing the default camera, upper left of the
        gear as seen from it (world frame; the gear is centred at the origin)."""
        d = -self.cam_dir
        right = np.cross(d, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.array([0.0, 0.0, 1.0])
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2] = right, up, np.cross(right, up)
        w = self.panel_size[0]
        T[:3, 3] = -right * (float(np.hypot(self.half[0], self.half[1])) + 0.6 * w) + up * float(self.half[2]) * 0.7
        return T

    def display(self, q) -> None:
        for path, T in self.placements(q).items():
            self.viewer[path].set_transform(T)
