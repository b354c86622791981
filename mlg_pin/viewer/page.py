"""The self-contained viewer page: the three.js viewer inlined, every scene command a ``data:``
URI, no network reference at all.  It plays an animation of frames and shows theta1, theta_ov,
the retraction moment, the unlock force and the frame's label in an HTML overlay that follows
``viewer.animator.time``.  The scene is recorded in-process (no server subprocess, no port) and
the file is written atomically."""
from __future__ import annotations

import html
import json
import os

import numpy as np

from ..files import write_text
from .frames import ViewerFrame, cycle_frames
from .scene import ACTUATOR_COLOUR, SNAP_TRANSITION_FRAMES, SPRING_COLOUR, _frame_text, _Scene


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
  var ids = ['theta1','theta_ov','retraction_moment','unlock_force','label'];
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
    from meshcat.servers.zmqserver import VIEWER_ROOT

    window, _ = _record_scene(gear, frames, fps, p, repetitions)
    texts = [_frame_text(gear, f) for f in frames]
    prov = gear.provenance(p) if hasattr(gear, "provenance") else {}
    payload = json.dumps(dict(fps=fps, frames=texts, title=title, provenance=prov)).replace("</", "<\\/")
    first = texts[0]
    with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as f:
        js = f.read()
    esc = html.escape
    overlay = (
        f"<div id='mlg-overlay'><div class='title'>{esc(title)}</div>"
        f"<div>theta1 = <span id='mlg-theta1'>{esc(first['theta1'])}</span> deg &nbsp; "
        f"theta_ov = <span id='mlg-theta_ov'>{esc(first['theta_ov'])}</span> deg</div>"
        f"<div>M_act = <span id='mlg-retraction_moment'>{esc(first['retraction_moment'])}</span> kN&middot;m &nbsp; "
        f"F_u = <span id='mlg-unlock_force'>{esc(first['unlock_force'])}</span> kN</div>"
        f"<div>frame <span id='mlg-frame'>1/{len(frames)}</span> &nbsp; "
        f"<span id='mlg-label'>{esc(first['label'])}</span></div>"
        f"<div id='mlg-source'>{esc(_source_text(prov))}</div>"
        f"<div id='mlg-legend'>lock spring<span style='background:#{SPRING_COLOUR:06x}'></span>"
        f"unlock actuator<span style='background:#{ACTUATOR_COLOUR:06x}'></span></div></div>")
    return ("<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>" + esc(title) + "</title>"
            "<style>" + _OVERLAY_CSS + "</style></head><body>" + overlay +
            "<div id='meshcat-pane'></div>\n<script>" + js + "</script>\n"
            "<script>var viewer = new MeshCat.Viewer(document.getElementById('meshcat-pane'));\n"
            + window.commands() + "</script>\n"
            "<script type='application/json' id='mlg-frames'>" + payload + "</script>\n"
            "<script>" + _OVERLAY_JS + "</script>\n</body></html>\n")


def _record_scene(gear, frames: list[ViewerFrame] | None, fps: float = 30, p: np.ndarray | None = None,
                  repetitions: int = 1, extra_qs=()):
    """The gear's meshcat scene recorded in-process, framed on ``frames`` (and ``extra_qs``), with
    ``frames`` as its animation (none if ``frames`` is None).  Returns (window, scene)."""
    import meshcat
    import meshcat.animation

    if frames is not None and not frames:
        raise ValueError("no frames to show")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    window = _RecordingWindow()
    scene = _Scene(gear, meshcat.Visualizer(window=window), p)
    qs = [np.asarray(f.q, float)[: gear.nq] for f in frames or ()]
    allq = qs + [np.asarray(q, float)[: gear.nq] for q in extra_qs]
    scene.frame_scene(allq)
    scene.display(allq[0])
    if frames is None:
        return window, scene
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
    return window, scene


def _source_text(prov: dict) -> str:
    """'model: mlg.urdf.xacro l4:=0.3284 (sha256 9e4f1b240300)': which file the page shows."""
    if not prov:
        return ""
    args = " ".join(f"{k}:={v}" for k, v in sorted(prov.get("xacro_args", {}).items()))
    sets = " ".join(f"{k}={v:g}" for k, v in sorted(prov.get("parameter_overrides_SI", {}).items()))
    parts = [os.path.basename(prov.get("model_file", "")), args, sets and f"set {sets} (SI)",
             prov.get("sha256") and f"(sha256 {prov['sha256'][:12]})"]
    return "model: " + " ".join(x for x in parts if x)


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
    write_text(path, text)
    return path


def write_cycle_viewer(path: str, gear, cycle, fps: float = 30) -> str:
    """The retraction/extension cycle (``analysis.cycle.Cycle``) as a page (the 3-D view alone;
    ``branch_page.write_branch_viewer`` adds the bifurcation diagrams)."""
    return write_static_html(path, gear, cycle_frames(gear, cycle), fps=fps,
                             title="mlg-pin: retraction and extension cycle")
