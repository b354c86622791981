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
        # what `mlg view` without BRANCH serves: unlock cases, no fold loci
        branch_page.write_branch_viewer(os.path.join(ARTIFACTS, "viewer_hover_cases.html"), gear,
                                        branch_page.views_from_cases(cases), title="mlg-pin: the unlock cases")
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

# After an action: the point shown (null if none), the 3-D scene's local position of the given
# nodes (meshcat paths), the overlay's point counter, and the longest time the page's main thread
# was busy since the last call (its own 20 ms heartbeat: a loaded machine's slow round trips to the
# browser do not count, a frozen page does).
_STATE = """((paths) => {
  const s = mlg.shown(), gap = Math.max(__hb.max, performance.now() - __hb.last); __hb.max = 0;
  const nodes = paths.map(p => { let n = viewer.scene_tree;
    for (const k of p) { n = n.children[k]; if (!n) return null; } const o = n.object.position; return [o.x, o.y, o.z]; });
  return {shown: s, nodes: nodes, frame: document.getElementById('mlg-frame').textContent, busy_s: gap / 1000};
})"""
_HEARTBEAT = ("(() => { window.__hb = {last: performance.now(), max: 0}; setInterval(() => { "
              "const t = performance.now(); __hb.max = Math.max(__hb.max, t - __hb.last); __hb.last = t; }, 20); })()")
# once the shown point is at the pixel xy (the target, or a point drawn within 5 px of it: plotly
# picks one of them) - and, after a click, is also the selected point: the page's state (_STATE)
_SHOWN_AT = """(([xy, clicked, paths]) => { const xyOf = (%s), ids = mlg.branches().map(b => b.id);
  const at = (s) => { const p = s && xyOf([ids.indexOf(s.id), s.index]); return !!p && Math.hypot(p[0] - xy[0], p[1] - xy[1]) < 5; };
  if (!at(mlg.shown()) || (clicked && !at(mlg.current()))) return false;
  return (%s)(paths); })""" % (_XY, _STATE)
_ALL_XY = """((ks) => ks.map(t => (%s)(t)))""" % _XY


def _drive(page, text, label):
    """Hover and click the first, last and special points of every branch (all of them in the
    state after loading; in every drop-down state, the chosen branch's first and last points and
    the next branch's first point), checking after each action that the page answers and shows
    the point with the gear there."""
    d = _payload(text)
    W = 7 * len(d["nodes"])
    node_paths = [n["path"] for n in d["nodes"]]
    poses = [np.frombuffer(base64.b64decode(b["data"]["poses"]), "<f4").reshape(b["n"], -1) for b in d["branches"]]
    branches = page.evaluate("mlg.branches()")
    assert [b["id"] for b in branches] == [b["id"] for b in d["branches"]]
    targets = {k: sorted({0, b["n"] - 1, *(s["index"] for s in b["special"])}) for k, b in enumerate(branches)}
    flat = [[k, i] for k in targets for i in targets[k]]
    counts = dict(branches=len(branches), hovers=0, clicks=0, states=0, outside_the_first_view=0,
                  repeated_after_a_slow_answer=0)
    busy = []
    page.evaluate(_HEARTBEAT)

    def check(st, what):
        busy.append(st["busy_s"])
        s = st["shown"]
        if s is None:
            return st["busy_s"]
        ks = next(j for j, b in enumerate(branches) if b["id"] == s["id"])
        want = poses[ks][s["index"], :W].reshape(-1, 7)[:, :3]
        assert np.abs(np.array(st["nodes"], float) - want).max() < 1e-5, f"{label}: the gear is not at {s} after {what}"
        n = branches[ks]["n"]
        along = n - 1 - s["index"] if d["branches"][ks]["reversed"] else s["index"]   # theta_ov increasing
        assert st["frame"] == f"{along + 1}/{n}", (what, st["frame"])
        return st["busy_s"]

    def settle(what):
        try:
            page.wait_for_function("true", timeout=15_000, polling=20)
        except Exception:
            raise AssertionError(f"{label}: the page did not answer within 15 s after {what}") from None
        gap = check(page.evaluate(_STATE, node_paths), what)
        assert gap < ANSWER_S, f"{label}: the page was busy {gap:.2f} s after {what}"

    # where each target is drawn in the view shown (around the folds, or the whole branches);
    # found again after every change of view
    view = {}

    def set_view(name):
        if view.get("name") != name:
            if "name" in view:
                page.click("#mlg-range")
                settle(f"the view of {name}")
            view["name"], view["xy"] = name, dict(zip(map(tuple, flat), page.evaluate(_ALL_XY, flat)))
        return view["xy"]

    set_view("folds")
    outside = {t for t, xy in view["xy"].items() if xy is None}

    def act(k, i, click=False, again=False):
        if (k, i) in outside:
            counts["outside_the_first_view"] += 1
        xy = set_view("whole" if (k, i) in outside else "folds")[(k, i)]
        assert xy is not None, f"{label}: {branches[k]['id']}[{i}] is drawn in neither view"
        what = f"{'clicking' if click else 'hovering'} {branches[k]['id']}[{i}]"
        # a click comes after the mouse reached the point, as a hand's does (plotly's hover is
        # throttled: a press right after a jump of the mouse would click the point hovered before)
        page.mouse.move(xy[0], xy[1])
        counts["hovers"] += 1
        gap = wait_shown(xy, False, what)
        if click and gap < ANSWER_S:
            page.mouse.down()
            page.mouse.up()
            counts["clicks"] += 1
            gap = wait_shown(xy, True, what)
        if gap >= ANSWER_S:
            # a frozen page stays frozen; a page starved of CPU by a loaded machine (2 cores shared
            # with other work) answers the second time: the action is repeated once
            assert not again, f"{label}: the page was busy {gap:.2f} s after {what}, twice"
            counts["repeated_after_a_slow_answer"] += 1
            page.mouse.move(2, 2)
            page.wait_for_timeout(300)
            act(k, i, click, again=True)

    def wait_shown(xy, clicked, what):
        try:
            st = page.wait_for_function(_SHOWN_AT, arg=[xy, clicked, node_paths], timeout=15_000, polling=20).json_value()
        except Exception:
            st = page.evaluate(_STATE, node_paths)
            raise AssertionError(f"{label}: after {what}, the page did not show the point within 15 s "
                                 f"(shown: {st['shown']}, busy {st['busy_s']:.2f} s)") from None
        return check(st, what)

    # the state right after loading: every target of every branch hovered and clicked (so the
    # next hover meets a branch's first point as the selected one, the state that froze the
    # page); those inside the first view first, then the rest in the whole-branches view
    counts["states"] += 1
    for k, i in sorted(flat, key=lambda t: tuple(t) in outside):
        act(k, i, click=True)
    # each drop-down choice (the shown point is then the branch's first point): hover its first
    # and last points and the next branch's first, click its first
    for k in targets:
        page.mouse.move(2, 2)
        set_view("folds")
        page.select_option("#mlg-branch", value=str(k))
        settle(f"choosing {branches[k]['id']}")
        page.wait_for_function(f"mlg.current().id === '{branches[k]['id']}'", timeout=15_000)
        counts["states"] += 1
        first = branches[k]["n"] - 1 if d["branches"][k]["reversed"] else 0
        act((k + 1) % len(branches), 0)
        act(k, branches[k]["n"] - 1 - first)
        act(k, first, click=True)
    counts["slowest_answer_s"] = round(max(busy), 3)
    counts["median_answer_s"] = round(float(np.median(busy)), 3)
    return counts


def _run(chromium, url, text, label, with_cycle):
    from playwright.sync_api import sync_playwright
    problems = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=HOVER_FLAGS, timeout=30_000)
        try:
            page = browser.new_page(viewport={"width": 1000, "height": 640})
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
    assert counts["branches"] == 9 and counts["states"] == 1 + 9 and counts["clicks"] > 30


def test_hover_and_click_never_freeze_the_live_page(chromium, hover_pages):
    _, url = hover_pages
    with urllib.request.urlopen(url, timeout=30) as r:
        text = r.read().decode("utf-8")
    with urllib.request.urlopen(url + "favicon.ico", timeout=30) as r:
        assert r.status == 204                   # what every browser asks for: no 404
    with _deadline(150):
        counts = _run(chromium, url, text, "live", False)
    assert counts["branches"] == 5 and counts["states"] == 1 + 5 and counts["clicks"] >= 20


# ----------------------------------------------------------------------------- the diagrams (finding 7)
_LAYOUT = """(() => {
  const d = document.getElementById('mlg-diagram'), L = d._fullLayout;
  const rects = [...d.querySelectorAll('.textpoint text, .annotation-text')].filter(t => t.textContent.trim())
    .map(t => { const r = t.getBoundingClientRect(); return [t.textContent, r.left, r.top, r.right, r.bottom]; });
  const legend = [...d.querySelectorAll('.legendtext')].map(t => t.textContent);
  const colours = {}; d.data.forEach(t => { if (t.mode === 'lines' && t.name && t.line) colours[t.name] = t.line.color; });
  const side = document.getElementById('mlg-side').getBoundingClientRect();
  const bottoms = ['mlg-diagram', 'mlg-loci'].map(id => document.getElementById(id)).filter(e => e.offsetParent !== null)
    .map(e => e.getBoundingClientRect().bottom);
  return {x: L.xaxis.range, y: L.yaxis.range, texts: rects, legend: legend, colours: colours,
          plots_bottom: Math.max(...bottoms), side_bottom: side.bottom, side_top: side.top};
})()"""


def _overlaps(rects):
    return [(a[0], b[0]) for n, a in enumerate(rects) for b in rects[n + 1:]
            if a[1] < b[3] and b[1] < a[3] and a[2] < b[4] and b[2] < a[4]]


def test_the_diagrams_read_at_a_glance(chromium, hover_pages, gear):
    from playwright.sync_api import sync_playwright
    static, url = hover_pages
    text = open(static, encoding="utf-8").read()
    d = _payload(text)
    folds_M = [np.frombuffer(base64.b64decode(b["data"]["M"]), "<f8")[s["index"]] / 1e3
               for b in d["branches"] if b["kind"] == "equilibria" for s in b["special"] if s["label"] == "LP"]
    assert folds_M
    with _deadline(120), sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=HOVER_FLAGS, timeout=30_000)
        try:
            out = {}
            for name, address in (("static", "file://" + static), ("live", url),
                                  ("cases", "file://" + os.path.join(ARTIFACTS, "viewer_hover_cases.html"))):
                page = browser.new_page(viewport={"width": 1200, "height": 760})
                page.goto(address, timeout=60_000)
                page.wait_for_function("window.mlg && window.mlg.ready", timeout=60_000)
                page.evaluate("mlg.stop()")
                page.wait_for_timeout(300)
                out[name] = page.evaluate(_LAYOUT)
                page.screenshot(path=os.path.join(ARTIFACTS, f"viewer_diagram_{name}.png"))
                if name == "static":
                    # words, not codes, for every special point and the ends; and every branch of
                    # equilibria runs with theta_ov increasing (the Home and End keys)
                    words, ends = page.evaluate("""(() => { const words = [], ends = {};
                      const key = (k) => document.dispatchEvent(new KeyboardEvent('keydown', {key: k, bubbles: true}));
                      const th = () => parseFloat(document.getElementById('mlg-theta_ov').textContent);
                      mlg.branches().forEach((b, k) => {
                        b.special.concat([{index: 0}, {index: b.n - 1}]).forEach(s => {
                          mlg.show(b.id, s.index); words.push(document.getElementById('mlg-label').textContent); });
                        if (b.group === 'case' || b.group === 'cycle') {
                          const sel = document.getElementById('mlg-branch'); sel.value = k; sel.dispatchEvent(new Event('change'));
                          key('Home'); const lo = th(); key('End'); ends[b.id] = [lo, th()]; }
                      });
                      return [words, ends]; })()""")
                    words, ends = set(words), {k: tuple(v) for k, v in ends.items()}
                page.close()
        finally:
            browser.close()
    s, live = out["static"], out["live"]
    # the axis opens on the part that matters: every fold (and zero load) inside, the +-60 kN*m
    # of the traces' bounds not
    assert s["x"][0] <= min(folds_M + [0.0]) and s["x"][1] >= max(folds_M), (s["x"], folds_M)
    assert s["x"][1] - s["x"][0] < 0.5 * 120.0, s["x"]
    # a key says what solid, dashed and the diamond mean
    assert {"stable (solid)", "unstable (dashed)", "fold: the gear snaps"} <= set(s["legend"]), s["legend"]
    # the cycle's three branches in three colours, none a case's
    cyc = {n: c for n, c in s["colours"].items() if n.startswith("cycle")}
    assert len(cyc) == 3 and len(set(cyc.values())) == 3, s["colours"]
    cases = {c for n, c in s["colours"].items() if n.startswith("F_u =") and "stop" not in n}
    assert not set(cyc.values()) & cases, s["colours"]
    # no text on the diagram overlaps another
    assert not _overlaps(s["texts"]) and not _overlaps(live["texts"]), (_overlaps(s["texts"]), _overlaps(live["texts"]))
    # plain words
    assert all(w not in t for t in words for w in ("EP", "LP", "CP", "not allowed")), words
    assert any("fold" in t for t in words) and any("end of the traced branch" in t for t in words)
    # one direction
    assert ends and all(lo < hi for lo, hi in ends.values()), ends
    # the plots fill the side panel, with fold loci or without (the cases alone left half of it empty)
    for o in out.values():
        assert o["plots_bottom"] > o["side_top"] + 0.9 * (o["side_bottom"] - o["side_top"]), o
    assert not _overlaps(out["cases"]["texts"])
