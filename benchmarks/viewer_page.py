"""Size, build time, load time and ``show()`` of the branch viewer page (``mlg_pin.viewer.branch_page``).

Two pages: ``mlg analyze``'s viewer.html of the bundled gear (``--analysis``: the analysis is run
once, ``mlg_pin.analysis.study.analyze``, then the page written from it as ``mlg analyze`` does,
``write_analysis_viewer``), and a synthetic page of N_BRANCHES branches of N_POINTS points of the
bundled gear (equilibria at prescribed theta_ov, the retraction moment solved: real states, real
poses).  Existing pages (e.g. another checkout's out/viewer.html) can be given as well.

Per page: its bytes by part (meshcat's viewer, the scene commands, plotly.js, the JSON data, the
page's script, the rest: markup and style); its build time in Python (the first build in the
process, as ``mlg analyze`` pays it with its imports, and the median of the next builds);
``LOADS`` loads in headless Chromium (Debian's /usr/bin/chromium, software WebGL, every hostname
blocked; the pages' loads interleaved, so that they share the machine's load alike), timing
``page.goto`` until ``window.mlg.ready`` (and the CPU time Chromium's processes spend on it,
which a shared machine stretches less than the wall time, split into the page's renderer process
and the GPU process); ``mlg.show`` (the median over 20 points of every load, then the median over
the loads); and one frame of the 3-D view rendered and rasterised (``FRAME_JS``, the same medians).

    .venv/bin/python benchmarks/viewer_page.py --analysis                 # this checkout; refreshes its doc section
    PYTHONPATH=/path/to/other/checkout .venv/bin/python benchmarks/viewer_page.py --analysis \\
        --label before --save /tmp/before.json --no-doc                   # the same figures for another checkout
    .venv/bin/python benchmarks/viewer_page.py --analysis --baseline /tmp/before.json   # the table with ratios

Only public API (``Gear.load``, ``continuation.Branch``, ``viewer.branch_page.BranchView``,
``write_branch_viewer``, ``write_analysis_viewer``, ``analysis.study.analyze``): it runs on older
checkouts too.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import before_after_arguments, before_sentence, machine_info, machine_line, publish, save_and_baseline  # noqa: E402

FLAGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1400,800",
         "--host-resolver-rules=MAP * ~NOTFOUND"]
TARGETS = dict(bytes=3e6, load_s=2.0, show_ms=20.0)
PARTS = ("meshcat", "scene", "plotly", "data", "script", "markup")


def synthetic_views(gear, n_branches: int, n_points: int):
    import continuation

    from mlg_pin.errors import GearError
    from mlg_pin.viewer.branch_page import BranchView
    views = []
    for j, F in enumerate(np.linspace(0.0, 6000.0, n_branches)):
        p = gear.parameter_vector(F_u=float(F), M_act=0.0)
        xs, ps, seed = [], [], None
        for t in np.linspace(math.radians(20.0), math.radians(150.0), n_points):
            try:
                x, pp = gear.static_state(float(t), p, seed=seed)
            except GearError:
                continue
            seed = x[: gear.nq]
            xs.append(x), ps.append(pp)
        x, P = np.array(xs), np.array(ps)
        n = len(x)
        th = np.array([gear.overcentre_angle(xi) for xi in x])
        br = continuation.Branch(param="M_act", param_names=list(gear.param_names), x=x, p=P,
                                 arclength=np.arange(n, dtype=float), tangent=np.zeros((n, x.shape[1] + 1)),
                                 observables={"theta_ov": th}, stability=np.where(np.arange(n) < n // 2, 1.0, -1.0),
                                 special_points=[], stop_reason="benchmark", success=True)
        views.append(BranchView(br, f"b{j}", f"F_u = {F / 1e3:.2f} kN", "case"))
    return views


def page_parts(path: str) -> dict:
    """The page's bytes (UTF-8) by part, told apart by their content (any version of the page)."""
    text = open(path, encoding="utf-8").read()
    parts = dict.fromkeys(PARTS, 0)
    scripts = list(re.finditer(r"<script([^>]*)>(.*?)</script>", text, re.S))
    for m in scripts:
        body, n = m.group(2), len(m.group(0).encode())
        if "application/json" in m.group(1):
            key = "data"
        elif "MeshCat.Viewer(" in body[:300]:
            key = "scene"
        elif "plotly.js" in body[:300]:
            key = "plotly"
        elif "main.min.js" in body[:300]:
            key = "meshcat"
        else:
            key = "script"
        parts[key] += n
    parts["markup"] = len(text.encode()) - sum(parts.values())
    parts["total"] = len(text.encode())
    return parts


SHOW_JS = ("(() => { const b = mlg.branches()[0], ts = []; "
           "for (let i = 0; i < 20; i++) { const t = performance.now(); "
           "mlg.show(b.id, i * Math.floor(b.n / 20)); ts.push(performance.now() - t); } "
           "ts.sort((x, y) => x - y); return (ts[9] + ts[10]) / 2; })()")


#: one frame of the 3-D view: meshcat's render, then a one-pixel readPixels, which waits until the
#: WebGL frame is rasterised (by SwiftShader on the CPU here); the median of 20
FRAME_JS = ("(() => { const gl = viewer.renderer.getContext(), px = new Uint8Array(4), ts = []; "
            "for (let i = 0; i < 20; i++) { const t = performance.now(); viewer.render(); "
            "gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); ts.push(performance.now() - t); } "
            "ts.sort((x, y) => x - y); return (ts[9] + ts[10]) / 2; })()")


def browser_cpu_s() -> dict:
    """pid -> (kind, CPU seconds, user + system) of every Chromium process under this one: a load's
    CPU cost, which the other work on a shared machine stretches far less than its wall time.  The
    kind is its ``--type`` ("renderer": the page's scripts, layout and paint; "gpu-process":
    SwiftShader's WebGL and the compositor; "browser" for the process without one)."""
    import psutil
    out = {}
    for c in psutil.Process().children(recursive=True):
        try:
            if "chrom" in c.name():
                t = c.cpu_times()
                kind = next((a[7:] for a in c.cmdline() if a.startswith("--type=")), "browser")
                out[c.pid] = (kind, t.user + t.system)
        except psutil.Error:
            continue
    return out


def cpu_spent(before: dict, after: dict, kind: str | None = None) -> float:
    """CPU seconds the processes (of ``kind``, or all) spent between two ``browser_cpu_s``."""
    return sum(t - before.get(pid, (k, 0.0))[1] for pid, (k, t) in after.items() if kind in (None, k))


def load_times(paths: list[str], loads: int) -> dict:
    """path -> dict(load_s=[...], cpu_s=[...], cpu_renderer_s=[...], cpu_gpu_s=[...], show_ms=[...],
    frame_ms=[...]): ``loads`` rounds, each loading every page once."""
    from playwright.sync_api import sync_playwright
    out = {p: dict(load_s=[], cpu_s=[], cpu_renderer_s=[], cpu_gpu_s=[], show_ms=[], frame_ms=[]) for p in paths}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=FLAGS)
        try:
            for _ in range(loads):
                for path in paths:
                    page = browser.new_page(viewport={"width": 1400, "height": 800})
                    cpu = browser_cpu_s()
                    t = time.perf_counter()
                    page.goto("file://" + os.path.abspath(path), timeout=120_000)
                    page.wait_for_function("window.mlg && window.mlg.ready", timeout=120_000)
                    out[path]["load_s"].append(time.perf_counter() - t)
                    now = browser_cpu_s()
                    out[path]["cpu_s"].append(cpu_spent(cpu, now))
                    out[path]["cpu_renderer_s"].append(cpu_spent(cpu, now, "renderer"))
                    out[path]["cpu_gpu_s"].append(cpu_spent(cpu, now, "gpu-process"))
                    out[path]["show_ms"].append(page.evaluate(SHOW_JS))
                    out[path]["frame_ms"].append(page.evaluate(FRAME_JS))
                    page.close()
        finally:
            browser.close()
    return out


def timed_builds(build, repeats: int) -> dict:
    """The first build's time and the median of ``repeats`` more (s)."""
    times = []
    for _ in range(1 + repeats):
        t = time.perf_counter()
        build()
        times.append(time.perf_counter() - t)
    return dict(build_first_s=times[0], build_s=statistics.median(times[1:]) if repeats else times[0])


def measure(a, d: str) -> dict:
    from mlg_pin import Gear
    from mlg_pin.viewer.branch_page import write_analysis_viewer, write_branch_viewer
    gear = Gear.load()
    pages, res = {}, {}
    if a.analysis:
        from mlg_pin.analysis.study import analyze
        an = analyze(gear, "exact")
        path = pages["analysis"] = os.path.join(d, "analysis.html")
        res["analysis"] = timed_builds(lambda: write_analysis_viewer(path, gear, an), a.builds)
    if a.branches:
        t = time.perf_counter()
        views = synthetic_views(gear, a.branches, a.points)
        t_trace = time.perf_counter() - t
        path = pages["synthetic"] = os.path.join(d, "synthetic.html")
        res["synthetic"] = timed_builds(lambda: write_branch_viewer(path, gear, views), min(a.builds, 1))
        res["synthetic"].update(states_s=t_trace, points=sum(len(v.branch) for v in views),
                                name=f"{a.branches} branches x {a.points} points")
    for p in a.pages:
        pages[p] = p
        res[p] = {}
    lt = load_times(list(pages.values()), a.loads)
    for key, path in pages.items():
        r = res[key]
        r.update(parts=page_parts(path), loads=lt[path]["load_s"], load_s=statistics.median(lt[path]["load_s"]),
                 cpu_s=statistics.median(lt[path]["cpu_s"]),
                 cpu_renderer_s=statistics.median(lt[path]["cpu_renderer_s"]),
                 cpu_gpu_s=statistics.median(lt[path]["cpu_gpu_s"]),
                 show_ms=statistics.median(lt[path]["show_ms"]),
                 frame_ms=statistics.median(lt[path]["frame_ms"]))
    return res


def table(now: dict, before: dict | None) -> str:
    lines = ["| page | quantity | " + ("before | " if before else "") + "now | target |",
             "|---|---|" + ("---:|" if before else "") + "---:|---|"]
    rows = [("bytes", "page size (MB)", lambda r: r["parts"]["total"] / 1e6, "{:.2f}")]
    rows += [(f"part {k}", f"  of it: {k} (kB)", (lambda k: lambda r: r["parts"][k] / 1e3)(k), "{:.0f}") for k in PARTS]
    rows += [("load_s", "load, median (s)", lambda r: r["load_s"], "{:.2f}"),
             ("cpu_s", "  its CPU time in Chromium's processes, median (s)", lambda r: r["cpu_s"], "{:.2f}"),
             ("cpu_renderer_s", "    of it: the page's renderer process (s)", lambda r: r.get("cpu_renderer_s"), "{:.2f}"),
             ("cpu_gpu_s", "    of it: the GPU process, SwiftShader and compositing (s)", lambda r: r.get("cpu_gpu_s"), "{:.2f}"),
             ("show_ms", "`show()`, median (ms)", lambda r: r["show_ms"], "{:.1f}"),
             ("frame_ms", "a frame of the 3-D view, rendered and rasterised, median (ms)", lambda r: r.get("frame_ms"), "{:.0f}"),
             ("build_first_s", "build in Python, first in the process (s)", lambda r: r.get("build_first_s"), "{:.2f}"),
             ("build_s", "build in Python, again (s)", lambda r: r.get("build_s"), "{:.2f}")]
    for page, r in now.items():
        if not isinstance(r, dict) or "parts" not in r:
            continue
        b = (before or {}).get(page)
        for key, label, get, fmt in rows:
            v = get(r)
            if v is None:
                continue
            bv = get(b) if b and "parts" in b else None
            tgt = TARGETS.get(key)
            tgt = "" if tgt is None or page == "synthetic" else f"<= {tgt / 1e6:g} MB" if key == "bytes" else f"<= {tgt:g}"
            lines.append(f"| {r.get('name', page)} | {label} | " + ((fmt.format(bv) if bv is not None else "n/a") + " | "
                                                                     if before else "") + f"{fmt.format(v)} | {tgt} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pages", nargs="*", help="existing pages to load as well")
    before_after_arguments(ap)
    ap.add_argument("--analysis", action="store_true", help="also run the analysis and time its page")
    ap.add_argument("--branches", type=int, default=20, help="synthetic page's branches (0: none)")
    ap.add_argument("--points", type=int, default=500)
    ap.add_argument("--loads", type=int, default=5)
    ap.add_argument("--builds", type=int, default=3, help="builds after the first one (analysis page)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        now = measure(a, d)
    now["label"], now["machine"] = a.label, machine_info(("pin", "numpy", "meshcat", "playwright"))
    before = save_and_baseline(a, now)
    md = ["## The branch viewer page (`benchmarks/viewer_page.py`)", "", machine_line(now["machine"]), "",
          "Load = `page.goto` (a new tab; it waits for the `load` event) until `window.mlg.ready` (both diagrams "
          "drawn, the gear rendered, the cycle started), headless Debian Chromium, software WebGL, the pages' "
          f"loads interleaved ({a.loads} each); `show()` = one `mlg.show` (gear, overlay, diagram cursor), the median "
          "over 20 points; a frame = meshcat's render and a one-pixel readPixels (the WebGL frame rasterised), the "
          "median over 20; build = writing the page from the traced branches in Python (see the script's docstring)."
          + before_sentence(before),
          "", table(now, before)]
    publish(a, "viewer_page", "viewer-page", "\n".join(md), now, before)


if __name__ == "__main__":
    main()
