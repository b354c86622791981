"""3-D views of the gear with meshcat, through Pinocchio's ``MeshcatVisualizer``.

Two outputs share one scene layout:

``write_static_html(path, gear, frames)``
    A self-contained page (three.js viewer inlined, every command a ``data:`` URI, no network
    reference at all) that plays an animation of the frames and shows theta1, theta_ov, M_act,
    F_u and the frame's label in an HTML overlay that follows ``viewer.animator.time``.  The
    scene is recorded in-process (no server subprocess, no port) and the file is written
    atomically.
``LiveViewer(gear)``
    meshcat's server on localhost (a subprocess that ``close()`` kills by PID), with ``show``
    and ``play``; the same numbers are drawn as a text panel in the scene and printed.

Scene (meshcat paths under ``/meshcat``)::

    gear                        root: paper frame turned 180 deg about X (Z down -> screen down),
                                shifted so that the centre of the animation sits at the origin
    gear/visuals/<link>/<geom>  the URDF visuals, one node per link, one per geometry
    gear/elements/<name>        the spring and actuators: unit line segments placed per frame

A frame is a ``ViewerFrame``; ``theta_sweep_frames`` and ``unlock_sweep_frames`` build the two
standard sequences (a kinematic sweep of theta_ov, and the quasi-static unlock with its snap at
the fold FP_u).
"""
from __future__ import annotations

import html
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import AssemblyError, GearError

class ViewerError(RuntimeError):
    """The viewer could not be started (e.g. meshcat's server did not come up)."""


#: label given to the first frame after a jump at the unlock fold
SNAP_LABEL = "snap at FP_u"
#: a snap is drawn as a transition this short (in frames): no visible interpolation across it
SNAP_TRANSITION_FRAMES = 1e-3

SPRING_COLOUR = 0x1FA830      # green
ACTUATOR_COLOUR = 0xD62728    # red
ROOT = "gear"


@dataclass
class ViewerFrame:
    """One frame of an animation: a configuration and the loads shown with it.

    ``q``: the tree joint angles (or a whole state ``x = (q, lam)``: the extra entries are
    ignored).  ``snap``: this frame is reached by a jump from the previous one (a fold): it is
    drawn without interpolation and, if ``label`` is empty, labelled ``SNAP_LABEL``.
    """
    q: np.ndarray
    unlock_force_N: float
    retraction_moment_Nm: float
    label: str = ""
    snap: bool = False


# ----------------------------------------------------------------------------- frame builders
def theta_sweep_frames(gear, p: np.ndarray | None = None, start: float | None = None,
                       stop: float = math.radians(45.0), n: int = 61, free: str = "M_act",
                       label: str = "theta_ov sweep") -> list[ViewerFrame]:
    """A kinematic sweep of theta_ov (rad) from ``start`` (default: the stop angle) to ``stop``.

    At every frame the equilibrium is solved for ``free`` (M_act or F_u) with
    ``gear.static_state``; where the force balance is singular (the load is unbounded, e.g.
    M_act at theta_ov = 0) the frame keeps the assembled configuration and shows the load as NaN.
    """
    p = gear.parameter_vector() if p is None else np.asarray(p, float)
    if start is None:
        start = _stop_angle(gear, p)
    if n < 2:
        raise ValueError("a sweep needs at least 2 frames")
    frames, seed = [], None
    for t in np.linspace(start, stop, n):
        q = gear.assemble(theta_ov=float(t), seed=seed)
        seed = q
        pp = p
        try:
            _, pp = gear.static_state(float(t), p, free=free, seed=q)
        except GearError:
            pp = p.copy()
            pp[gear.param_index(free)] = float("nan")
        frames.append(ViewerFrame(q.copy(), float(pp[gear.param_index("F_u")]),
                                  float(pp[gear.param_index("M_act")]), label))
    return frames


def unlock_sweep_frames(gear, p: np.ndarray | None = None, n_before: int = 40, n_after: int = 12,
                        theta_max: float = math.radians(175.0), step: float = math.radians(1.0)
                        ) -> list[ViewerFrame]:
    """The quasi-static unlock: F_u rises from the lock-link stop; at the fold FP_u (the first
    maximum of F_u along theta_ov) the gear snaps to the next equilibrium with the same F_u,
    then F_u rises a little further along that branch.

    ``p`` fixes everything but F_u (e.g. a retraction moment ``M_act``).  Without a fold in
    ``[stop angle, theta_max]`` the frames just follow the F_u(theta_ov) curve.
    """
    p = gear.parameter_vector() if p is None else np.asarray(p, float)
    iF, iM = gear.param_index("F_u"), gear.param_index("M_act")
    t0 = _stop_angle(gear, p)

    def solve(t, seed):
        x, pp = gear.static_state(float(t), p, free="F_u", seed=seed)
        return x[: gear.nq].copy(), float(pp[iF])

    thetas, qs, fs = [], [], []
    seed = None
    for t in np.arange(t0, theta_max + 1e-12, step):
        try:
            q = gear.assemble(theta_ov=float(t), seed=seed)
        except AssemblyError:
            if qs:
                break               # past the reach of the mechanism
            raise
        try:
            q, f = solve(t, q)
        except GearError:
            continue                # a singular force balance (pole of F_u): skip the sample
        seed = q
        thetas.append(float(t)), qs.append(q), fs.append(f)
    if len(fs) < 3:
        raise GearError("the unlock sweep found fewer than 3 equilibria")
    fs_a = np.array(fs)
    k = next((i for i in range(1, len(fs) - 1) if fs_a[i] >= fs_a[i - 1] and fs_a[i + 1] < fs_a[i]), None)

    def frame(q, f, label="F_u rising", snap=False):
        return ViewerFrame(q, f, float(p[iM]), label, snap)

    if k is None:
        idx = np.unique(np.linspace(0, len(fs) - 1, n_before + n_after).round().astype(int))
        return [frame(qs[i], fs[i]) for i in idx]
    # refine the fold: golden-section on F_u(theta) around sample k
    a, b = thetas[k - 1], thetas[k + 1]
    for _ in range(40):
        c1, c2 = b - 0.618 * (b - a), a + 0.618 * (b - a)
        if solve(c1, qs[k])[1] > solve(c2, qs[k])[1]:
            b = c2
        else:
            a = c1
    t_fold = 0.5 * (a + b)
    q_fold, f_fold = solve(t_fold, qs[k])
    idx = np.unique(np.linspace(0, k, n_before - 1).round().astype(int))
    frames = [frame(qs[i], fs[i]) for i in idx if thetas[i] < t_fold]
    frames.append(frame(q_fold, f_fold, "fold FP_u"))
    # the snap target: the next theta past the fold where F_u comes back to f_fold (a true
    # crossing, not the sign change of a pole where the balance is singular)
    target = None
    for j in range(k + 1, len(fs) - 1):
        lo, hi = fs_a[j] - f_fold, fs_a[j + 1] - f_fold
        if lo * hi > 0 or lo == hi:
            continue
        a, b, fa = thetas[j], thetas[j + 1], lo
        qa = qs[j]
        try:
            for _ in range(50):
                m = 0.5 * (a + b)
                qm, fm = solve(m, qa)
                if (fm - f_fold) * fa > 0:
                    a, fa, qa = m, fm - f_fold, qm
                else:
                    b = m
            qm, fm = solve(0.5 * (a + b), qa)
        except GearError:
            continue
        if abs(fm - f_fold) < 1e-6 * max(1.0, abs(f_fold)) and j > k + 1:
            target = (0.5 * (a + b), qm, fm, j)
            break
    if target is None:
        return frames
    t_s, q_s, f_s, j = target
    frames.append(frame(q_s, f_s, SNAP_LABEL, snap=True))
    # continue along the new branch in the direction in which F_u rises
    direction = 1.0 if fs_a[j + 1] > fs_a[j] else -1.0
    h = (abs(thetas[1] - thetas[0])) / 4.0
    t, q = t_s, q_s
    for _ in range(n_after):
        t += direction * h
        try:
            q, f = solve(t, q)
        except GearError:
            break
        if f < f_fold or abs(f) > 2.0 * abs(f_fold):
            break
        frames.append(frame(q, f, "F_u rising past FP_u"))
    return frames


def _stop_angle(gear, p) -> float:
    if gear.stop_parameter is not None:
        return float(p[gear.param_index(gear.stop_parameter)])
    return math.radians(-10.0)


# ----------------------------------------------------------------------------- scene
def format_value(v: float) -> str:
    """How the overlay prints a number: two decimals, no negative zero."""
    s = f"{v:.2f}"
    return "0.00" if s == "-0.00" else s


def _frame_text(gear, fr: ViewerFrame) -> dict:
    q = np.asarray(fr.q, float)[: gear.nq]
    label = fr.label or (SNAP_LABEL if fr.snap else "")

    def fmt(v, scale=1.0):
        return "n/a" if not math.isfinite(v) else format_value(v * scale)

    return dict(theta1=fmt(math.degrees(gear.retraction_angle(q))),
                theta_ov=fmt(math.degrees(gear.overcentre_angle(q))),
                M_act=fmt(fr.retraction_moment_Nm, 1e-3), F_u=fmt(fr.unlock_force_N, 1e-3),
                label=label, snap=bool(fr.snap))


def _text_line(t: dict) -> str:
    return (f"theta1 = {t['theta1']} deg   theta_ov = {t['theta_ov']} deg   "
            f"M_act = {t['M_act']} kN*m   F_u = {t['F_u']} kN" + (f"   [{t['label']}]" if t["label"] else ""))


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
    T[:3, :3] = _rotation_x_to(d / length) @ np.diag([length, 1.0, 1.0])
    return T


def _rotation_x_to(u: np.ndarray) -> np.ndarray:
    x = np.array([1.0, 0.0, 0.0])
    v = np.cross(x, u)
    c = float(x @ u)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([-1.0, -1.0, 1.0])
    K = pin.skew(v)
    return np.eye(3) + K + K @ K / (1.0 + c)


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


def _PlaneGeometry(width, height):
    return _plane_geometry_class()(width, height)


class _Scene:
    """The gear in one meshcat Visualizer: visuals by link, element lines, root and camera."""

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

        self.vis = GearVisualizer(model, self.visual_model, self.visual_model)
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
            colour = ACTUATOR_COLOUR if name in actuator_names else SPRING_COLOUR
            geom = mg.PointsGeometry(np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]))
            self.viewer[f"{ROOT}/elements/{name}"].set_object(
                mg.Line(geom, mg.LineBasicMaterial(color=colour, linewidth=4)))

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
        rep = self.gear.configuration_report(q, self.p)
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
    def frame_scene(self, qs) -> None:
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
        pos = dist * self.cam_dir                  # front-right, a little above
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


# ----------------------------------------------------------------------------- static page
class _RecordingWindow:
    """Stands in for meshcat's ViewerWindow: keeps the scene tree in-process (no server)."""
    server_proc = None
    web_url = "(none)"

    def __init__(self):
        from meshcat.servers.tree import SceneTree
        self.tree = SceneTree()

    def send(self, cmd):
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node
        c = cmd.lower()
        path = [s for s in c["path"].split("/") if s]
        data = umsgpack.packb(c)
        t = c["type"]
        if t == "delete":
            if not path:
                self.tree = SceneTree()
            else:
                parent = find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
            return
        n = find_node(self.tree, path)
        if t == "set_transform":
            n.transform = data
        elif t == "set_object":
            n.object = data
            n.properties = []
        elif t == "set_property":
            n.properties.append(data)
        elif t == "set_animation":
            n.animation = data

    def commands(self) -> str:
        from meshcat.servers.tree import walk
        from meshcat.servers.zmqserver import create_command
        out = []
        for n in walk(self.tree):
            blobs = ([n.object] if n.object is not None else []) + list(n.properties)
            blobs += [n.transform] if n.transform is not None else []
            blobs += [n.animation] if n.animation is not None else []
            out.extend(create_command(b) for b in blobs)
        return "".join(out)


_OVERLAY_CSS = """
body{margin:0;font-family:sans-serif}
#meshcat-pane{width:100vw;height:100vh;overflow:hidden}
#mlg-overlay{position:absolute;left:10px;top:10px;z-index:10;background:rgba(255,255,255,.85);
 color:#111;padding:8px 12px;border-radius:6px;font:14px/1.45 monospace;pointer-events:none;
 box-shadow:0 1px 4px rgba(0,0,0,.3)}
#mlg-overlay .title{font-weight:bold;margin-bottom:2px}
#mlg-label{color:#b00;font-weight:bold}
#mlg-legend span{display:inline-block;width:14px;height:3px;vertical-align:middle;margin:0 4px 0 10px}
"""

_OVERLAY_JS = """
(function(){
  var data = JSON.parse(document.getElementById('mlg-frames').textContent);
  var ids = ['theta1','theta_ov','M_act','F_u','label'];
  var el = {}; ids.forEach(function(k){ el[k] = document.getElementById('mlg-' + k); });
  var fr = document.getElementById('mlg-frame');
  var shown = -1;
  function frameAt(t){
    var i = Math.floor(t * data.fps + 1e-6);
    return Math.max(0, Math.min(data.frames.length - 1, i));
  }
  function show(i){
    var f = data.frames[i];
    ids.forEach(function(k){ el[k].textContent = f[k]; });
    fr.textContent = (i + 1) + '/' + data.frames.length;
    shown = i;
  }
  window.mlgOverlay = {data: data, frameAt: frameAt, show: show, shown: function(){ return shown; }};
  function tick(){
    var t = (window.viewer && viewer.animator) ? (viewer.animator.time || 0) : 0;
    var i = frameAt(t);
    if (i !== shown) show(i);
    requestAnimationFrame(tick);
  }
  tick();
})();
"""


def build_static_html(gear, frames: list[ViewerFrame], fps: float = 30,
                      title: str = "mlg-pin: main landing gear", p: np.ndarray | None = None,
                      repetitions: int = 1) -> str:
    """The text of the static page (see ``write_static_html``)."""
    import meshcat
    import meshcat.animation
    from meshcat.servers.zmqserver import VIEWER_ROOT

    if not frames:
        raise ValueError("no frames to show")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    window = _RecordingWindow()
    scene = _Scene(gear, meshcat.Visualizer(window=window), p)
    qs = [np.asarray(f.q, float)[: gear.nq] for f in frames]
    scene.frame_scene(qs)
    scene.display(qs[0])
    anim = meshcat.animation.Animation(default_framerate=fps)
    prev = None
    for i, (fr, q) in enumerate(zip(frames, qs)):
        cur = scene.placements(q)
        if fr.snap and prev is not None and i > 0:
            # hold the previous pose until just before this frame: the jump is instantaneous
            _keyframe(anim, scene.viewer, i - SNAP_TRANSITION_FRAMES, prev)
        _keyframe(anim, scene.viewer, i, cur)
        prev = cur
    if len(frames) == 1:
        _keyframe(anim, scene.viewer, 1, prev)
    scene.viewer.set_animation(anim, play=True, repetitions=repetitions)

    texts = [_frame_text(gear, f) for f in frames]
    payload = json.dumps(dict(fps=fps, frames=texts, title=title)).replace("</", "<\\/")
    first = texts[0]
    with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as f:
        js = f.read()
    esc = html.escape
    overlay = (
        f"<div id='mlg-overlay'><div class='title'>{esc(title)}</div>"
        f"<div>theta1 = <span id='mlg-theta1'>{esc(first['theta1'])}</span> deg &nbsp; "
        f"theta_ov = <span id='mlg-theta_ov'>{esc(first['theta_ov'])}</span> deg</div>"
        f"<div>M_act = <span id='mlg-M_act'>{esc(first['M_act'])}</span> kN&middot;m &nbsp; "
        f"F_u = <span id='mlg-F_u'>{esc(first['F_u'])}</span> kN</div>"
        f"<div>frame <span id='mlg-frame'>1/{len(frames)}</span> &nbsp; "
        f"<span id='mlg-label'>{esc(first['label'])}</span></div>"
        f"<div id='mlg-legend'>lock spring<span style='background:#{SPRING_COLOUR:06x}'></span>"
        f"unlock actuator<span style='background:#{ACTUATOR_COLOUR:06x}'></span></div></div>")
    return ("<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>" + esc(title) + "</title>"
            "<style>" + _OVERLAY_CSS + "</style></head><body>" + overlay +
            "<div id='meshcat-pane'></div>\n<script>" + js + "</script>\n"
            "<script>var viewer = new MeshCat.Viewer(document.getElementById('meshcat-pane'));\n"
            + window.commands() + "</script>\n"
            "<script type='application/json' id='mlg-frames'>" + payload + "</script>\n"
            "<script>" + _OVERLAY_JS + "</script>\n</body></html>\n")


def _keyframe(anim, viewer, frame: float, placements: dict[str, np.ndarray]) -> None:
    with anim.at_frame(viewer, frame) as fr:
        for path, T in placements.items():
            node = fr[path]
            R = T[:3, :3]
            scale = np.linalg.norm(R, axis=0)
            Tn = T.copy()
            Tn[:3, :3] = R / np.where(scale > 0, scale, 1.0)
            node.set_transform(Tn)
            node.set_property("scale", "vector3", [float(s) for s in scale])


def write_static_html(path: str | os.PathLike, gear, frames: list[ViewerFrame], fps: float = 30,
                      title: str = "mlg-pin: main landing gear", p: np.ndarray | None = None,
                      repetitions: int = 1) -> str:
    """Write a self-contained page animating ``frames``; returns the path.

    The page is written to a temporary file in the same directory and moved into place with
    ``os.replace``: a failure leaves any previous file untouched and no partial file behind.
    ``p``: the parameters used for the element end points (default: the file's values).
    """
    text = build_static_html(gear, frames, fps=fps, title=title, p=p, repetitions=repetitions)
    path = os.fspath(path)
    _atomic_write_text(path, text)
    return path


def _atomic_write_text(path: str, text: str) -> None:
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix="." + os.path.basename(path) + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


# ----------------------------------------------------------------------------- live viewer
def _die_with_parent():            # runs in the child between fork and exec
    try:
        import ctypes
        import signal
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)          # PR_SET_PDEATHSIG = 1
    except Exception:
        pass


def _drain(stream) -> None:
    try:
        while stream.read(4096):
            pass
    except (OSError, ValueError):
        pass


def _start_meshcat_server(timeout: float):
    """``python -m meshcat.servers.zmqserver`` as meshcat starts it, plus: the kernel kills it
    when we die, its output is drained (never blocks on a full pipe), startup has a timeout.
    Returns the Popen with ``zmq_url`` and ``web_url`` attributes."""
    import selectors
    import subprocess
    import threading
    import meshcat

    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
    proc = subprocess.Popen([sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                            env=env, start_new_session=True,
                            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
    zmq_url = web_url = None
    deadline = time.monotonic() + timeout
    fd = proc.stdout.fileno()
    sel = selectors.DefaultSelector()
    sel.register(fd, selectors.EVENT_READ)
    buf = b""
    try:
        while web_url is None:
            if proc.poll() is not None:
                raise ViewerError(f"the meshcat server exited at startup (exit code {proc.returncode})")
            left = deadline - time.monotonic()
            if left <= 0:
                raise ViewerError(f"the meshcat server did not start within {timeout:g} s")
            if not sel.select(timeout=min(left, 0.5)):
                continue
            chunk = os.read(fd, 4096)          # raw reads: nothing hides in a Python buffer
            if not chunk:
                proc.wait(timeout=5)
                continue
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for raw in lines:
                line = raw.decode("utf-8", "replace").strip()
                key, _, value = line.partition("=")
                if key == "zmq_url":
                    zmq_url = value
                elif key == "web_url" and zmq_url:
                    web_url = value
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        sel.close()
    threading.Thread(target=_drain, args=(proc.stdout,), daemon=True).start()
    proc.zmq_url, proc.web_url = zmq_url, web_url
    return proc


class LiveViewer:
    """meshcat's web server on localhost, showing the gear.

    ``url`` is the address to open, ``pid`` the server's process id.  The server is a
    subprocess in its own session; ``close()`` (also on ``with`` exit and at interpreter exit)
    kills exactly that PID, since meshcat 0.3.2's ``Visualizer.close()`` does not stop it.  On
    Linux the server also gets SIGKILL from the kernel if this process dies without cleaning up
    (``PR_SET_PDEATHSIG``), so a crash or ``kill -9`` leaves no server behind.
    """

    def __init__(self, gear, p: np.ndarray | None = None, quiet: bool = False, timeout: float = 30.0):
        import atexit
        import contextlib
        import io
        import meshcat

        self.gear = gear
        self.p = gear.parameter_vector() if p is None else np.asarray(p, float)
        self._proc = None
        self._proc = _start_meshcat_server(timeout)
        self.pid = self._proc.pid
        atexit.register(self.close)
        try:
            with contextlib.redirect_stdout(io.StringIO()):     # meshcat prints the URL itself
                self._meshcat = meshcat.Visualizer(zmq_url=self._proc.zmq_url)
        except BaseException:
            self.close()
            raise
        try:
            self.url = self._meshcat.url()
            self._scene = _Scene(gear, self._meshcat, self.p)
            self._framed = False
            self._text_node = self._meshcat["overlay_text"]
        except BaseException:
            self.close()
            raise
        if not quiet:
            print(f"meshcat viewer: {self.url}", flush=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def frame_scene(self, qs) -> None:
        """Aim the camera at the gear over the configurations ``qs``."""
        self._scene.frame_scene([np.asarray(q, float)[: self.gear.nq] for q in qs])
        self._framed = True

    def show(self, q, p: np.ndarray | None = None, frame: ViewerFrame | None = None) -> None:
        """Display configuration q (and, with ``frame``, its numbers as a text panel)."""
        if p is not None:
            self._scene.p = self.p = np.asarray(p, float)
        q = np.asarray(q, float)[: self.gear.nq]
        if not self._framed:
            self.frame_scene([q])
        self._scene.display(q)
        if frame is None:
            iF, iM = self.gear.param_index("F_u"), self.gear.param_index("M_act")
            frame = ViewerFrame(q, float(self.p[iF]), float(self.p[iM]))
        self._set_text(_frame_text(self.gear, frame))

    def play(self, frames: list[ViewerFrame], fps: float = 30, echo: bool = False) -> None:
        """Step through ``frames`` at ``fps``: a snap is one step (no interpolation)."""
        if not frames:
            return
        self.frame_scene([f.q for f in frames])
        for fr in frames:
            t0 = time.monotonic()
            self.show(fr.q, frame=fr)
            if echo:
                print(_text_line(_frame_text(self.gear, fr)), flush=True)
            time.sleep(max(0.0, 1.0 / fps - (time.monotonic() - t0)))

    def _set_text(self, t: dict) -> None:
        """A text panel in the scene (meshcat 0.3.2 has no HUD): a PNG texture on a plane to the
        side of the gear, facing the default camera."""
        import io
        import meshcat.geometry as mg
        from PIL import Image, ImageDraw
        lines = [f"theta1   = {t['theta1']} deg", f"theta_ov = {t['theta_ov']} deg",
                 f"M_act    = {t['M_act']} kN*m", f"F_u      = {t['F_u']} kN", t["label"]]
        img = Image.new("RGB", (512, 256), (255, 255, 255))
        d = ImageDraw.Draw(img)
        try:
            from PIL import ImageFont
            font = ImageFont.load_default(size=30)
        except TypeError:                       # Pillow < 10.1
            font = None
        for i, line in enumerate(lines):
            d.text((14, 8 + 48 * i), line, fill=(180, 0, 0) if i == 4 else (20, 20, 20), font=font)
        buf = io.BytesIO()
        img.save(buf, format="PNG")
        tex = mg.ImageTexture(image=mg.PngImage(buf.getvalue()))
        self._text_node.set_object(_PlaneGeometry(*self._scene.panel_size),
                                   mg.MeshBasicMaterial(map=tex))
        self._text_node.set_transform(self._scene.panel_pose())

    def close(self) -> None:
        """Kill the server subprocess (by its PID) and wait for it; safe to call twice."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            sock = getattr(getattr(self, "_meshcat", None) and self._meshcat.window, "zmq_socket", None)
            if sock is not None:
                sock.close(linger=0)
        except Exception:
            pass
        if proc.poll() is None:
            proc.kill()
        try:
            proc.wait(timeout=10)
        except Exception:
            print(f"mlg: warning: meshcat server PID {proc.pid} did not exit", file=sys.stderr)
        for stream in (proc.stdout, proc.stderr):
            try:
                if stream is not None:
                    stream.close()
            except Exception:
                pass

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None
