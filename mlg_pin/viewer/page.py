"""The self-contained viewer page: the three.js viewer inlined, every scene command a ``data:``
URI, no network reference at all.  It plays an animation of frames and shows theta1, theta_ov,
the retraction moment, the unlock force and the frame's label in an HTML overlay that follows
``viewer.animator.time``.  The scene is recorded in-process (no server subprocess, no port) and
the file is written atomically.  Its HTML, CSS and JavaScript are ``static/page.*``."""
from __future__ import annotations

import html
import os

import numpy as np

from ..errors import InputError
from ..files import write_text
from .assets import fill, meshcat_js, script_json, static_text
from .frames import ViewerFrame, cycle_frames
from .scene import ACTUATOR_COLOUR, SNAP_TRANSITION_FRAMES, SPRING_COLOUR, GearScene, frame_text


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


def build_static_html(gear, frames: list[ViewerFrame], fps: float = 30,
                      title: str = "mlg-pin: main landing gear", p: np.ndarray | None = None,
                      repetitions: int = 1) -> str:
    """The text of the static page (see ``write_static_html``)."""
    window, _ = record_scene(gear, frames, fps, p, repetitions)
    texts = [frame_text(gear, f) for f in frames]
    prov = gear.provenance(p) if hasattr(gear, "provenance") else {}
    first = texts[0]
    esc = html.escape
    return fill("page.html", title=esc(title), css=static_text("page.css"),
                theta1=esc(first["theta1"]), theta_ov=esc(first["theta_ov"]),
                retraction_moment=esc(first["retraction_moment"]), unlock_force=esc(first["unlock_force"]),
                n_frames=str(len(frames)), label=esc(first["label"]), source=esc(source_text(prov)),
                spring_colour=f"{SPRING_COLOUR:06x}", actuator_colour=f"{ACTUATOR_COLOUR:06x}",
                meshcat_js=meshcat_js(), scene_commands=window.commands(),
                frames=script_json(dict(fps=fps, frames=texts, title=title, provenance=prov)),
                overlay_js=static_text("page.js"))


def record_scene(gear, frames: list[ViewerFrame] | None, fps: float = 30, p: np.ndarray | None = None,
                 repetitions: int = 1, extra_qs=()):
    """The gear's meshcat scene recorded in-process, framed on ``frames`` (and ``extra_qs``), with
    ``frames`` as its animation (none if ``frames`` is None).  Returns (window, scene): the
    window's ``commands()`` are the scene as the page's script, the ``GearScene`` places the
    nodes (the branch page poses them itself).  Shared by this page and ``branch_page``."""
    import meshcat
    import meshcat.animation

    if frames is not None and not frames:
        raise InputError("no frames to show")
    if not fps > 0:
        raise InputError(f"fps must be positive, got {fps}")
    window = _RecordingWindow()
    scene = GearScene(gear, meshcat.Visualizer(window=window), p)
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


def source_text(prov: dict) -> str:
    """'model: mlg.urdf.xacro l4:=0.3284 (sha256 9e4f1b240300)': which file the page shows (from
    ``gear.provenance()``), the line under the overlay of this page and of ``branch_page``."""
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
