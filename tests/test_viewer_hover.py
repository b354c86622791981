"""The branch viewer never freezes (issue 19 finding 2): real mouse events (Playwright's
page.mouse) hover and click the first, last and special points of every branch, in every state of
the branch drop-down, on the offline page (`mlg analyze`'s viewer.html) and on the live page
(`mlg view BRANCH ...`, the real command, served from its own process).  After every action the
page answers within 1 s, shows the point under the mouse (the gear's nodes at that point's
poses, computed by Python: see test_viewer.py for their check against Pinocchio), and nothing
goes wrong: no page error, no console error, no failed request (the live page once logged a 404).

Before the fix, a hover while the shown point was a branch's first point threw "Maximum call
stack size exceeded" (a restyle of the cursor trace made plotly re-run the hover, which
restyled...) and the tab stopped answering; in viewer.html hover did nothing until a click.
"""
import base64
import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from types import SimpleNamespace

import numpy as np
import pytest

from test_viewer_browser import ARTIFACTS, FLAGS, _deadline, chromium  # noqa: F401  (fixture)

ANSWER_S = float(os.environ.get("MLG_ANSWER_S", "1.0"))                 # the page must answer within this after every action
# every host name fails, except the loopback the live page is served on
HOVER_FLAGS = [f for f in FLAGS if not f.startswith("--host-resolver-rules")] + [
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1"]


@pytest.fixture(scope="module")
def hover_pages(gear, tmp_path_factory):
    """(static page path, live page URL) with the same branches; the live page is `mlg view`'s
    own server (killed at the end)."""
    from mlg_pin.analysis.cycle import retraction_cycle
    from mlg_pin.analysis.unlock import unlock_case
    from mlg_pin.viewer import branch_page
    from mlg_pin.analysis.unlock import fold_locus
    tmp = tmp_path_factory.mktemp("hover")
    cases = [unlock_case(gear, F) for F in (0.0, 3500.0)]
    locus = fold_locus(gear, cases[1].branches["above"].points("LP")[0])
    stems = []
    for c in cases:
        for piece, br in c.branches.items():
            br.metadata = {**br.metadata, **gear.provenance()}
            stems.append(br.save(str(tmp / f"case_{c.unlock_force / 1e3:g}kN_{piece}"))[1])
    locus.metadata = {**locus.metadata, **gear.provenance()}
    stems.append(locus.save(str(tmp / "fold_locus_above"))[1])
    # the live page: the command itself, blocking, on a free port
    proc = subprocess.Popen([sys.executable, "-m", "mlg_pin.cli", "view", *stems, "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        cyc = retraction_cycle(gear, 6000.0)
        a = SimpleNamespace(cases=cases, cycle=cyc, loci={"above": locus})
        os.makedirs(ARTIFACTS, exist_ok=True)
        static = branch_page.write_analysis_viewer(os.path.join(ARTIFACTS, "viewer_hover.html"), gear, a)
        url, deadline = None, time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            m = re.search(r"mlg viewer: (http://127\.0\.0\.1:\d+/)", line)
            url = m.group(1) if m else None
        assert url, f"mlg view did not serve: {proc.stderr.read() if proc.poll() is not None else ''}"
        yield static, url
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _payload(text):
    m = re.search(r"<script type='application/json' id='mlg-data'>(.*?)</script>", text, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


# client coordinates of point i of branch k on its plot, or null when it is not drawn there
_XY = """(([k, i]) => {
  const b = mlg.branches()[k];
  const div = document.getElementById(b.group === 'locus' ? 'mlg-loci' : 'mlg-diagram'), L = div._fullLayout;
  if (!div.data || !L) return null;
  for (const tr of div.data) {
    if (!tr.customdata || (tr.xaxis && tr.xaxis !== 'x')) continue;
    const j = tr.customdata.findIndex(c => c && c[0] === k && c[1] === i);
    if (j < 0) continue;
    const px = L.xaxis.l2p(tr.x[j]), py = L.yaxis.l2p(tr.y[j]);
    if (!(px >= 0 && px <= L.xaxis._length && py >= 0 && py <= L.yaxis._length)) return null;
    const r = div.getBoundingClientRect();
    return [r.left + L.xaxis._offset + px, r.top + L.yaxis._offset + py];
  }
  return null;
})"""

# the 3-D scene's local position of the given nodes (meshcat paths), and the overlay's point text
_NODES = """((paths) => paths.map(p => { let n = viewer.scene_tree;
  for (const k of p) { n = n.children[k]; if (!n) return null; } const o = n.object.position; return [o.x, o.y, o.z]; }))"""


def _drive(page, text, label):
    """Hover and click every branch's first/last/special points in every drop-down state."""
    d = _payload(text)
    W = 7 * len(d["nodes"])
    node_paths = [n["path"] for n in d["nodes"]]
    poses = [np.frombuffer(base64.b64decode(b["data"]["poses"]), "<f4").reshape(b["n"], -1) for b in d["branches"]]
    branches = page.evaluate("mlg.branches()")
    assert [b["id"] for b in branches] == [b["id"] for b in d["branches"]]
    targets = {k: sorted({0, b["n"] - 1, *(s["index"] for s in b["special"])}) for k, b in enumerate(branches)}
    counts = dict(hovers=0, clicks=0, states=0, outside_the_first_view=0)
    lags = []
    page.evaluate("(() => { window.__hb = {last: performance.now(), max: 0}; setInterval(() => { "
                  "const t = performance.now(); __hb.max = Math.max(__hb.max, t - __hb.last); __hb.last = t; }, 20); })()")

    def answers(what=""):
        # frozen or not: the page's own heartbeat (a 20 ms timer) records the longest time its main
        # thread was busy since the last check; it must stay under ANSWER_S.  (Measured in the
        # page, so a loaded machine's slow round trips to the browser do not count.)
        try:
            page.wait_for_function("true", timeout=15_000, polling=20)
        except Exception:
            raise AssertionError(f"{label}: the page did not answer after {what}") from None
        gap = page.evaluate("(() => { const g = Math.max(__hb.max, performance.now() - __hb.last); "
                            "__hb.max = 0; return g / 1000; })()")
        lags.append(gap)
        assert gap < ANSWER_S, f"{label}: the page was busy {gap:.2f} s after {what}"

    def check_shown(k, i, xy, what):
        # the shown point is the target, or a point drawn at the same pixel (plotly picks one)
        try:
            page.wait_for_function(
                """(([xy, xyOf]) => { const s = mlg.shown(); if (!s) return false;
                   const k = mlg.branches().findIndex(b => b.id === s.id);
                   const p = (eval(xyOf))([k, s.index]); return p && Math.hypot(p[0] - xy[0], p[1] - xy[1]) < 2.5; })""",
                arg=[xy, _XY], timeout=ANSWER_S * 1000)
        except Exception as exc:
            raise AssertionError(f"{label}: {what} of {branches[k]['id']}[{i}] at {xy}: the page did not show it "
                                 f"within {ANSWER_S} s (shown: {page.evaluate('mlg.shown()')}) - {exc}") from None
        s = page.evaluate("mlg.shown()")
        ks = next(j for j, b in enumerate(branches) if b["id"] == s["id"])
        got = np.array(page.evaluate(_NODES, node_paths), float)
        want = poses[ks][s["index"], :W].reshape(-1, 7)[:, :3]
        assert np.abs(got - want).max() < 1e-5, f"{label}: the gear is not at {s} after the {what}"
        n = branches[ks]["n"]
        along = n - 1 - s["index"] if d["branches"][ks]["reversed"] else s["index"]   # theta_ov increasing
        assert page.inner_text("#mlg-frame") == f"{along + 1}/{n}"
        return s

    def hover(k, i, click=False):
        xy = page.evaluate(_XY, [k, i])
        if xy is None:
            # outside the part of the diagram shown first (the folds): show the whole branches
            page.click("#mlg-range")
            answers("showing the whole branches")
            try:
                counts["outside_the_first_view"] += 1
                return hover(k, i, click)
            finally:
                page.click("#mlg-range")
                answers("zooming back to the folds")
        assert xy is not None, f"{label}: {branches[k]['id']}[{i}] is not drawn on its plot"
        page.mouse.move(xy[0], xy[1])
        answers(f"hovering {branches[k]['id']}[{i}]")
        counts["hovers"] += 1
        s = check_shown(k, i, xy, "hover")
        if click:
            page.mouse.click(xy[0], xy[1])
            answers(f"clicking {branches[k]['id']}[{i}]")
            counts["clicks"] += 1
            page.wait_for_function("(s) => { const c = mlg.current(); return c.id === s.id && c.index === s.index; }",
                                   arg=s, timeout=ANSWER_S * 1000)
            check_shown(k, i, xy, "click")

    # the state right after loading: every target of every branch, hovered and clicked
    counts["states"] += 1
    for k in targets:
        for i in targets[k]:
            hover(k, i, click=True)
    # each drop-down choice (the shown point is then the branch's first point): its own targets
    # hovered and clicked, and the first point of every other branch hovered
    for k in targets:
        page.mouse.move(2, 2)
        page.select_option("#mlg-branch", value=str(k))
        answers(f"choosing {branches[k]['id']}")
        page.wait_for_function(f"mlg.current().id === '{branches[k]['id']}'",
                               timeout=ANSWER_S * 1000)
        counts["states"] += 1
        for i in targets[k]:
            hover(k, i, click=True)
            page.select_option("#mlg-branch", value=str(k))       # back to the first point
            answers(f"choosing {branches[k]['id']} again")
        for j in targets:
            if j != k:
                hover(j, 0)
    counts["slowest_answer_s"] = round(max(lags), 3)
    counts["answers_over_0.3_s"] = sum(g > 0.3 for g in lags)
    counts["median_answer_s"] = round(float(np.median(lags)), 3)
    return counts


def _run(chromium, url, text, label, with_cycle):
    from playwright.sync_api import sync_playwright
    problems = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=HOVER_FLAGS, timeout=30_000)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 760})
            page.set_default_timeout(20_000)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}")
                    if m.type in ("error", "warning") and "WebGL" not in m.text and "GPU stall" not in m.text else None)
            page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url} {r.failure}"))
            page.on("response", lambda r: problems.append(f"HTTP {r.status}: {r.url}") if r.status >= 400 else None)
            page.goto(url, timeout=60_000)
            page.wait_for_function("window.mlg && window.mlg.ready", timeout=60_000)
            if with_cycle:
                assert page.evaluate("mlg.current().mode") == "cycle"
            t0 = time.monotonic()
            counts = _drive(page, text, label)
            if with_cycle:
                # hover while the cycle plays: shows the point (the cycle pauses)
                page.click("#mlg-cycle")
                page.wait_for_function("mlg.current().mode === 'cycle'", timeout=ANSWER_S * 1000)
                xy = page.evaluate(_XY, [0, 0])
                page.mouse.move(xy[0] + 40, xy[1] + 40)
                page.mouse.move(*xy)
                page.wait_for_function("mlg.shown() !== null && mlg.current().mode === 'branch'", timeout=ANSWER_S * 1000)
            elapsed = time.monotonic() - t0
            page.mouse.move(2, 2)
            page.wait_for_timeout(200)           # late errors of the last action
            page.screenshot(path=os.path.join(ARTIFACTS, f"viewer_hover_{label}.png"))
        finally:
            browser.close()
    assert not problems, problems
    print(f"{label}: {counts} in {elapsed:.1f} s")
    return counts


def test_hover_and_click_never_freeze_the_offline_page(chromium, hover_pages):
    static, _ = hover_pages
    with _deadline(150):
        counts = _run(chromium, "file://" + static, open(static, encoding="utf-8").read(), "static", True)
    assert counts["states"] == 1 + 10 and counts["clicks"] > 30


def test_hover_and_click_never_freeze_the_live_page(chromium, hover_pages):
    _, url = hover_pages
    with urllib.request.urlopen(url, timeout=30) as r:
        text = r.read().decode("utf-8")
    with urllib.request.urlopen(url + "favicon.ico", timeout=30) as r:
        assert r.status == 204                   # what every browser asks for: no 404
    with _deadline(150):
        counts = _run(chromium, url, text, "live", False)
    assert counts["states"] == 1 + 7 and counts["clicks"] > 20
