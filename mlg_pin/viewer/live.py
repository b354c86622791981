"""The live viewer: meshcat's web server on 127.0.0.1 only, showing the gear and playing frames.

The server is a subprocess in its own session that ``LiveViewer.close()`` kills by PID (meshcat
0.3.2's ``Visualizer.close()`` does not stop it); on Linux the kernel also kills it if this
process dies (``PR_SET_PDEATHSIG``)."""
from __future__ import annotations

import os
import sys
import time

import numpy as np

from .. import interrupts
from ..errors import InputError, MlgError
from ..units import DISPLAY
from .frames import ViewerFrame, stop_angle_or, theta_sweep_frames
from .scene import GearScene, frame_text, plane_geometry, text_line


_DEG = DISPLAY["rad"][1]          # rad -> deg, for the messages


class ViewerError(MlgError):
    """The viewer could not be started (e.g. meshcat's server did not come up)."""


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
    """meshcat's server as meshcat starts it, but through ``meshcat_server.py`` so that every
    socket listens on 127.0.0.1 only (meshcat's own listens on all interfaces), plus: the kernel
    kills it when we die, its output is drained (never blocks on a full pipe), startup has a timeout.
    Returns the Popen with ``zmq_url`` and ``web_url`` attributes."""
    import selectors
    import subprocess
    import threading
    import meshcat

    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
    # our wrapper of meshcat's server: the same server, but its web port listens on 127.0.0.1 only
    server = os.path.join(os.path.dirname(os.path.abspath(__file__)), "meshcat_server.py")
    proc = subprocess.Popen([sys.executable, "-u", server],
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
            self._scene = GearScene(gear, self._meshcat, self.p)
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
            r = self.gear.roles
            frame = ViewerFrame(q, r.unlock_force.value(self.p) if r.unlock_force.present else 0.0,
                                r.retraction_moment.value(self.p))
        self._set_text(frame_text(self.gear, frame))

    def play(self, frames: list[ViewerFrame], fps: float = 30, echo: bool = False) -> None:
        """Step through ``frames`` at ``fps``: a snap is one step (no interpolation)."""
        if not frames:
            return
        self.frame_scene([f.q for f in frames])
        for fr in frames:
            t0 = time.monotonic()
            self.show(fr.q, frame=fr)
            if echo:
                print(text_line(frame_text(self.gear, fr)), flush=True)
            time.sleep(max(0.0, 1.0 / fps - (time.monotonic() - t0)))

    def _set_text(self, t: dict) -> None:
        """A text panel in the scene (meshcat 0.3.2 has no HUD): a PNG texture on a plane to the
        side of the gear, facing the default camera."""
        import io
        import meshcat.geometry as mg
        from PIL import Image, ImageDraw
        lines = [f"theta1   = {t['theta1']} deg", f"theta_ov = {t['theta_ov']} deg",
                 f"M_act    = {t['retraction_moment']} kN*m", f"F_u      = {t['unlock_force']} kN", t["label"]]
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
        self._text_node.set_object(plane_geometry(*self._scene.panel_size),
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


def serve_sweep(gear, p: np.ndarray, theta_ov: float | None, sweep_to: float, n_frames: int = 61,
                fps: float = 20.0, block: bool = True) -> None:
    """``mlg view``: the gear assembled at theta_ov (rad; default the stop angle), then a
    kinematic sweep from the stop to ``sweep_to`` (rad), on a live viewer whose address is
    printed.  With ``block`` it replays the sweep until Ctrl-C; the server is killed on exit."""
    stop = stop_angle_or(gear, p)
    theta = stop if theta_ov is None else theta_ov
    if sweep_to <= stop:
        raise InputError(f"--sweep-to {sweep_to * _DEG:g} deg must be above the stop angle {stop * _DEG:g} deg")
    if not fps > 0:
        raise InputError(f"--fps must be positive, got {fps:g}")
    q = gear.assemble(theta_ov=theta)
    # absurd loads (--set k=1e300) overflow to inf/NaN, which the panel shows as such: no
    # RuntimeWarning lines on stderr
    with np.errstate(over="ignore", invalid="ignore"):
        frames = theta_sweep_frames(gear, p, start=stop, stop=sweep_to, n=n_frames)
    r = gear.roles
    start = ViewerFrame(q, r.unlock_force.value(p) if r.unlock_force.present else 0.0,
                        r.retraction_moment.value(p), "assembled")
    with LiveViewer(gear, p, quiet=True) as lv:
        print(f"meshcat viewer: {lv.url}  (server PID {lv.pid})", flush=True)
        lv.frame_scene([start.q] + [f.q for f in frames])
        lv.show(q, frame=start)
        print(f"assembled at theta_ov = {gear.overcentre_angle(q) * _DEG:.2f} deg, "
              f"theta1 = {gear.retraction_angle(q) * _DEG:.3f} deg", flush=True)
        if not block:
            lv.play(frames, fps=fps)
            lv.show(q, frame=start)
            return
        print("sweeping theta_ov; Ctrl-C to stop", flush=True)
        try:
            while True:
                lv.play(frames, fps=fps)
                time.sleep(1.0)
                lv.play(frames[::-1], fps=fps)
                lv.show(q, frame=start)
                time.sleep(1.0)
        except KeyboardInterrupt:           # Ctrl-C: how a blocking viewer is stopped
            interrupts.accepted()
            print("", flush=True)


class PageServer:
    """One page served over HTTP on 127.0.0.1 only, from a thread of this process (no
    subprocess: nothing can outlive us).  ``url`` is its address; ``close()`` (also on ``with``
    exit) stops the thread and closes the socket.  ``port=0`` picks a free port."""

    HOST = "127.0.0.1"

    def __init__(self, text: str, port: int = 0):
        import http.server
        import threading

        body = text.encode("utf-8")

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                if self.path.split("?")[0] == "/favicon.ico":
                    # every browser asks for it: "no icon" without a 404 in the page's console
                    self.send_response(204)
                    self.end_headers()
                    return
                if self.path.split("?")[0] not in ("/", "/index.html", "/viewer.html"):
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *a):          # no access log on stderr
                pass

        try:
            self._httpd = http.server.ThreadingHTTPServer((self.HOST, port), Handler)
        except OSError as exc:
            raise ViewerError(f"cannot listen on {self.HOST}:{port}: {exc.strerror or exc}") from None
        self._httpd.daemon_threads = True
        self.address = self._httpd.server_address
        self.url = f"http://{self.address[0]}:{self.address[1]}/"
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="mlg-viewer", daemon=True)
        self._thread.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        httpd, self._httpd = getattr(self, "_httpd", None), None
        if httpd is None:
            return
        httpd.shutdown()
        httpd.server_close()
        self._thread.join(timeout=10)

    @property
    def running(self) -> bool:
        return self._httpd is not None and self._thread.is_alive()


def serve_branches(text: str, block: bool = True, port: int = 0) -> None:
    """``mlg view BRANCH ...``: serve the branch page (``branch_page``) on 127.0.0.1 and print its
    address; with ``block``, until Ctrl-C.  The server is a thread of this process."""
    with PageServer(text, port) as srv:
        print(f"mlg viewer: {srv.url}", flush=True)
        if not block:
            return
        print("open it in a browser; Ctrl-C to stop", flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:           # Ctrl-C: how a blocking viewer is stopped
            interrupts.accepted()
            print("", flush=True)
