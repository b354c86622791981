"""The self-contained viewer page: the three.js viewer inlined, every scene command a ``data:``
URI, no network reference at all.  It plays an animation of frames and shows theta1, theta_ov,
the retraction moment, the unlock force and the frame's label in an HTML overlay that follows
``viewer.animator.time``.  The scene is recorded in-process (no server subprocess, no port) and
the file is written atomically.  Its HTML, CSS and JavaScript are ``static/page.*``."""
from __future__ import annotations

import html
import os

import numpy as np
import pinocchio as pin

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
        """The scene as JavaScript that builds it before the next script runs.  meshcat's own
        ``create_command`` wraps each command in a ``fetch()`` of a data: URI: applied later, in
        promise callbacks, so under load the page's script ran first, found scene nodes missing
        and had its first poses overwritten by the recorded initial transforms when those
        arrived (a hover in the first second showed the gear back on the stop)."""
        import base64
        from meshcat.servers.tree import walk
        out = ["(function(){ function bytes(s){ var t = atob(s), u = new Uint8Array(t.length); "
               "for (var i = 0; i < t.length; i++) u[i] = t.charCodeAt(i); return u; }\n"]
        for n in walk(self.tree):
            blobs = ([n.object] if n.object is not None else []) + list(n.properties)
            blobs += [n.transform] if n.transform is not None else []
            blobs += [n.animation] if n.animation is not None else []
            out.extend(f'viewer.handle_command_bytearray(bytes("{base64.b64encode(b).decode("ascii")}"));\n'
                       for b in blobs)
        out.append("})();")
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
                meshcat_js=meshcat_js(), renderer_js=static_text("renderer.js"), scene_commands=window.commands(),
                frames=script_json(dict(fps=fps, frames=texts, title=title, provenance=prov)),
                overlay_js=static_text("page.js"))


def record_scene(gear, frames: list[ViewerFrame] | None, fps: float = 30, p: np.ndarray | None = None,
                 repetitions: int = 1, extra_qs=(), distance_factor: float = 1.0, play: bool = True):
    """The gear's meshcat scene recorded in-process, framed on ``frames`` (and ``extra_qs``), with
    ``frames`` as its animation (none if ``frames`` is None), playing from the start if ``play``
    (else the page's script starts it).  Returns (window, scene): the
    window's ``commands()`` are the scene as the page's script, the ``GearScene`` places the
    nodes (the branch page poses them itself).  Shared by this page and ``branch_page``."""
    import meshcat

    if frames is not None and not frames:
        raise InputError("no frames to show")
    if not fps > 0:
        raise InputError(f"fps must be positive, got {fps}")
    window = _RecordingWindow()
    scene = GearScene(gear, meshcat.Visualizer(window=window), p)
    qs = [np.asarray(f.q, float)[: gear.nq] for f in frames or ()]
    allq = qs + [np.asarray(q, float)[: gear.nq] for q in extra_qs]
    scene.frame_scene(allq, distance_factor)
    scene.display(allq[0])
    if frames is not None:
        window.send(_Animation(frames, [scene.placements(q) for q in qs], fps, repetitions, play))
    return window, scene


class _Animation:
    """meshcat's ``set_animation`` command with every track as two typed arrays (three.js's
    ``KeyframeTrack`` JSON form ``times``/``values``, msgpack's Float32Array extension that
    meshcat's page decodes): meshcat's own ``Animation`` writes one map of float64 per key, 3.3
    times the bytes, and packing it took most of the page's build.  three.js keeps a track's
    times and values as Float32Array either way, so the browser plays the same numbers.

    Per node a position, quaternion and scale track, one key per frame; before a snap frame a
    key ``SNAP_TRANSITION_FRAMES`` earlier holds the previous pose (the jump is instantaneous)."""

    def __init__(self, frames, placements: list[dict[str, np.ndarray]], fps: float, repetitions: int,
                 play: bool = True):
        times, rows = [], []
        for i, (fr, cur) in enumerate(zip(frames, placements)):
            if fr.snap and i > 0:
                times.append(i - SNAP_TRANSITION_FRAMES)
                rows.append(rows[-1])
            times.append(float(i))
            rows.append(cur)
        if len(frames) == 1:
            times.append(1.0)
            rows.append(rows[-1])
        self.times = np.array(times, np.float32)
        self.rows, self.fps, self.repetitions, self.play = rows, fps, repetitions, play

    def lower(self) -> dict:
        import umsgpack

        def track(name, kind, values):
            return {"name": name, "type": kind, "times": umsgpack.Ext(0x17, self.times.tobytes()),
                    "values": umsgpack.Ext(0x17, np.ascontiguousarray(values, np.float32).tobytes())}

        clips = []
        for path in self.rows[0]:
            T = np.array([r[path] for r in self.rows])
            scale = np.linalg.norm(T[:, :3, :3], axis=1)           # the column norms
            R = T[:, :3, :3] / np.where(scale > 0, scale, 1.0)[:, None, :]
            quat = np.array([pin.Quaternion(r).coeffs() for r in R])          # x, y, z, w as three.js
            clips.append({"path": "/meshcat/" + path, "clip": {
                "fps": self.fps, "name": "default",
                "tracks": [track(".position", "vector3", T[:, :3, 3]), track(".quaternion", "quaternion", quat),
                           track(".scale", "vector3", scale)]}})
        return {"type": "set_animation", "animations": clips,
                "options": {"play": self.play, "repetitions": self.repetitions}, "path": ""}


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
