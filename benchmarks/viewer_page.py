"""Size and load time of the branch viewer page (``mlg_pin.viewer.branch_page``) with many branches.

Builds a page of N_BRANCHES branches of N_POINTS points of the bundled gear (equilibria at
prescribed theta_ov, the retraction moment solved: real states, real poses) and opens it
LOADS times in headless Chromium (Debian's /usr/bin/chromium, software WebGL, every hostname
blocked), timing ``page.goto`` until ``window.mlg.ready``; then times ``mlg.show`` (the median
over 20 points).  Optionally also times an existing page (e.g. ``mlg analyze``'s out/viewer.html).

    .venv/bin/python benchmarks/viewer_page.py [--branches 20] [--points 500] [--loads 3] [PAGE.html ...]
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import time

import numpy as np

FLAGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1400,800",
         "--host-resolver-rules=MAP * ~NOTFOUND"]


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


def load_times(path: str, loads: int) -> dict:
    from playwright.sync_api import sync_playwright
    out = dict(load_s=[], show_ms=None)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=FLAGS)
        try:
            for _ in range(loads):
                page = browser.new_page(viewport={"width": 1400, "height": 800})
                t = time.perf_counter()
                page.goto("file://" + os.path.abspath(path), timeout=120_000)
                page.wait_for_function("window.mlg && window.mlg.ready", timeout=120_000)
                out["load_s"].append(time.perf_counter() - t)
                # one show() (gear + overlay + diagram cursor): the median over 20 points
                ms = page.evaluate("(() => { const b = mlg.branches()[0], ts = []; "
                                   "for (let i = 0; i < 20; i++) { const t = performance.now(); "
                                   "mlg.show(b.id, i * Math.floor(b.n / 20)); ts.push(performance.now() - t); } "
                                   "ts.sort((x, y) => x - y); return (ts[9] + ts[10]) / 2; })()")
                out["show_ms"] = ms
                page.close()
        finally:
            browser.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--branches", type=int, default=20)
    ap.add_argument("--points", type=int, default=500)
    ap.add_argument("--loads", type=int, default=3)
    ap.add_argument("pages", nargs="*", help="existing pages to time as well")
    a = ap.parse_args()
    from mlg_pin import Gear
    from mlg_pin.viewer.branch_page import write_branch_viewer
    gear = Gear.load()
    t = time.perf_counter()
    views = synthetic_views(gear, a.branches, a.points)
    t_trace = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "viewer.html")
        t = time.perf_counter()
        write_branch_viewer(path, gear, views)
        t_build = time.perf_counter() - t
        size = os.path.getsize(path)
        r = load_times(path, a.loads)
    npts = sum(len(v.branch) for v in views)
    print(f"{a.branches} branches x {a.points} points ({npts} points): states {t_trace:.1f} s, page built in "
          f"{t_build:.1f} s, {size / 1e6:.2f} MB; load (median of {a.loads}) {statistics.median(r['load_s']):.2f} s "
          f"[{', '.join(f'{x:.2f}' for x in r['load_s'])}]; show() {r['show_ms']:.1f} ms")
    for pg in a.pages:
        r = load_times(pg, a.loads)
        print(f"{pg}: {os.path.getsize(pg) / 1e6:.2f} MB; load (median of {a.loads}) "
              f"{statistics.median(r['load_s']):.2f} s; show() {r['show_ms']:.1f} ms")


if __name__ == "__main__":
    main()
