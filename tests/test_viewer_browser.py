"""The static viewer page really draws the gear: headless Chromium (Debian's /usr/bin/chromium,
software WebGL) opens tests/artifacts/viewer.html with every hostname blocked, plays/seeks the
animation, and the screenshot tests/artifacts/viewer.png shows the gear.

Without Chromium or Playwright the test is skipped, unless CI is set: then it fails.
"""
import math
import os
import shutil
import signal
from contextlib import contextmanager

import numpy as np
import pytest

from mlg_pin import viewer

HERE = os.path.dirname(os.path.abspath(__file__))
ARTIFACTS = os.path.join(HERE, "artifacts")
CHROMIUM = "/usr/bin/chromium"
LINKS = ("strut", "side_stay_upper", "side_stay_lower", "lock_link_lower", "lock_link_upper")
# BROWSER-NOTES: SwiftShader WebGL in headless mode; never --use-gl=swiftshader or
# --disable-software-rasterizer (white page).  Playwright adds --headless and its own profile dir.
FLAGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--no-first-run", "--window-size=1000,800", "--host-resolver-rules=MAP * ~NOTFOUND"]
W, H = 1000, 800
TREE = "viewer.scene_tree.children.meshcat.children.gear.children"


def _unavailable(reason):
    if os.environ.get("CI"):
        pytest.fail(f"CI is set but {reason}")
    pytest.skip(reason)


@contextmanager
def _deadline(seconds):
    """Fail instead of hanging if the browser stops answering."""
    def on_alarm(signum, frame):
        raise TimeoutError(f"browser test exceeded {seconds} s")
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def chromium():
    if not (os.path.exists(CHROMIUM) or shutil.which("chromium")):
        _unavailable("Debian chromium is not installed (apt-get install chromium; `make test` does it)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        _unavailable("the playwright package is not installed (pip install playwright)")
    return CHROMIUM if os.path.exists(CHROMIUM) else shutil.which("chromium")


@pytest.fixture(scope="module")
def sweep(gear):
    p = gear.parameter_vector(M_act=20000.0)
    frames = viewer.unlock_sweep_frames(gear, p, n_before=14, n_after=4)
    snap = next(i for i, f in enumerate(frames) if f.snap)
    os.makedirs(ARTIFACTS, exist_ok=True)
    path = viewer.write_static_html(os.path.join(ARTIFACTS, "viewer.html"), gear, frames, fps=30,
                                    title="mlg-pin browser test: unlock sweep", p=p)
    return path, frames, snap


def _seek_js(t):
    return (f"(() => {{ const a = viewer.animator; a.pause(); a.time = {t}; a.seek({t}); "
            f"viewer.render(); return a.time; }})()")


def _wheel_js():
    # world position of the wheel (a strut visual): moves with theta1
    return (f"(() => {{ const v = {TREE}.visuals.children.strut.children; "
            "const n = v[Object.keys(v).sort().slice(-1)[0]]; const p = new MeshCat.THREE.Vector3(); "
            "n.object.updateMatrixWorld(true); n.object.getWorldPosition(p); return [p.x, p.y, p.z]; })()")


def test_browser_draws_the_gear_and_plays_the_snap(chromium, sweep, gear):
    from PIL import Image, ImageChops
    from playwright.sync_api import sync_playwright

    path, frames, snap = sweep
    fps = 30
    shot = os.path.join(ARTIFACTS, "viewer.png")
    errors = []
    with _deadline(120), sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=FLAGS, timeout=30_000)
        try:
            page = browser.new_page(viewport={"width": W, "height": H})
            page.set_default_timeout(20_000)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto("file://" + path, timeout=30_000)
            # the scene commands apply asynchronously: wait for every link and both lines
            links = " && ".join(f"v.children['{n}'] !== undefined" for n in LINKS)
            page.wait_for_function(
                "(() => { try { const g = " + TREE + "; const v = g.visuals; "
                "return " + links + " && g.elements.children['lock_spring'] !== undefined && "
                "g.elements.children['unlock_actuator'] !== undefined && "
                "viewer.animator.duration > 0; } catch (e) { return false; } })()", timeout=30_000)
            # existence through .children (scene_tree.find would create missing nodes)
            present = page.evaluate(
                "(() => { const v = " + TREE + ".visuals.children; return " + str(list(LINKS)) +
                ".filter(n => v[n] !== undefined && Object.keys(v[n].children).length > 0); })()")
            assert present == list(LINKS)
            assert page.evaluate("viewer.animator.duration") == pytest.approx((len(frames) - 1) / fps, abs=1e-6)

            # the animation plays by itself: the time advances
            page.wait_for_function("viewer.animator.time > 0", timeout=20_000)

            # the snap: half-way between the frame before it and the snap frame the gear still
            # shows the frame before (no interpolation), then it has jumped
            page.evaluate(_seek_js((snap - 1) / fps))
            before = np.array(page.evaluate(_wheel_js()))
            page.evaluate(_seek_js((snap - 0.5) / fps))
            halfway = np.array(page.evaluate(_wheel_js()))
            page.evaluate(_seek_js(snap / fps))
            after = np.array(page.evaluate(_wheel_js()))
            assert np.linalg.norm(after - before) > 0.5, "the snap moves the wheel"
            assert np.linalg.norm(halfway - before) < 1e-3, "the snap is interpolated"
            # the overlay follows viewer.animator.time
            page.wait_for_function(f"window.mlgOverlay && mlgOverlay.shown() === {snap}", timeout=10_000)
            label = page.inner_text("#mlg-label")
            th = page.inner_text("#mlg-theta_ov")
            assert label == viewer.SNAP_LABEL
            assert th == viewer.format_value(math.degrees(gear.overcentre_angle(frames[snap].q)))

            # the screenshot: the down-locked gear at the fold, just before the snap
            k = snap - 1
            page.evaluate(_seek_js(k / fps))
            page.wait_for_function(f"mlgOverlay.shown() === {k}", timeout=10_000)
            assert page.inner_text("#mlg-theta_ov") == viewer.format_value(math.degrees(gear.overcentre_angle(frames[k].q)))
            assert page.inner_text("#mlg-theta1") == viewer.format_value(math.degrees(gear.retraction_angle(frames[k].q)))
            page.wait_for_timeout(300)
            page.screenshot(path=shot, timeout=20_000)
            # the same view without the gear: what the gear adds to the picture
            page.evaluate("(() => { " + TREE.rsplit(".children", 1)[0] + ".object.visible = false; "
                          "viewer.render(); })()")
            page.wait_for_timeout(300)
            bare = os.path.join(ARTIFACTS, "viewer_background.png")
            page.screenshot(path=bare, timeout=20_000)
        finally:
            browser.close()

    assert not [e for e in errors if "WebGL" in e or "Error" in e], errors
    img = Image.open(shot).convert("RGB")
    assert img.size == (W, H)
    colours = img.getcolors(1 << 20)
    assert colours is not None and len(colours) > 50, "blank page (WebGL failed?)"
    diff = np.asarray(ImageChops.difference(img, Image.open(bare).convert("RGB"))).max(axis=2) > 30
    diff[:200, :450] = False                      # the text overlay does not count
    ys, xs = np.nonzero(diff)
    assert diff.mean() > 0.015, f"the gear covers only {diff.mean():.2%} of the picture"
    # the gear is in the middle of the view and spans most of its height (it hangs down)
    assert 0.3 * W < xs.mean() < 0.7 * W and 0.25 * H < ys.mean() < 0.75 * H
    assert ys.max() - ys.min() > 0.45 * H
    rgb = np.asarray(img).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    orange = (r > 170) & (g > 70) & (g < 180) & (b < 90) & diff      # the lock links
    grey = (abs(r - g) < 20) & (abs(g - b) < 25) & (r < 200) & diff  # strut, wheel, airframe
    assert orange.sum() > 150, "lock links (orange) not visible"
    assert grey.sum() > 3000, "strut (grey) not visible"


# ----------------------------------------------------------------------------- the branch page
@pytest.fixture(scope="module")
def branch_page_file(gear):
    from mlg_pin.analysis.cycle import retraction_cycle
    from mlg_pin.analysis.unlock import unlock_case
    from mlg_pin.viewer import branch_page
    cases = [unlock_case(gear, F) for F in (0.0, 3500.0)]
    cyc = retraction_cycle(gear, 6000.0)
    views = branch_page.views_from_cases(cases)
    os.makedirs(ARTIFACTS, exist_ok=True)
    path = branch_page.write_branch_viewer(os.path.join(ARTIFACTS, "viewer_branches.html"), gear, views, cyc,
                                           title="mlg-pin browser test: branches")
    return path, cases, viewer.cycle_frames(gear, cyc)


def _node_matrices_js():
    # every visual node's local matrix under the root, column-major, after three.js updates it
    return ("(() => { const out = {}; const v = " + TREE + ".visuals.children; "
            "for (const link of Object.keys(v)) for (const g of Object.keys(v[link].children)) { "
            "const o = v[link].children[g].object; o.updateMatrix(); out[link + '/' + g] = Array.from(o.matrix.elements); } "
            "return out; })()")


def test_branch_page_links_the_diagram_to_the_gear(chromium, branch_page_file, gear):
    import pinocchio as pin
    from PIL import Image
    from playwright.sync_api import sync_playwright

    from mlg_pin.model import statics
    path, cases, frames = branch_page_file
    br = cases[1].branches["above"]
    fold = br.points("LP")[0].index
    errors, requests = [], []
    with _deadline(150), sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=FLAGS, timeout=30_000)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 800})
            page.set_default_timeout(30_000)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("request", lambda r: requests.append(r.url))
            page.goto("file://" + path, timeout=60_000)
            page.wait_for_function("window.mlg && window.mlg.ready && viewer.animator.duration > 0", timeout=60_000)

            # the API: the branches with their special points
            listed = {b["id"]: b for b in page.evaluate("mlg.branches()")}
            assert {"case_0kN_above", "case_3.5kN_above", "case_3.5kN_below", "stop_0kN"} <= set(listed)
            b = listed["case_3.5kN_above"]
            assert b["n"] == len(br) and b["parameter"] == "M_act"
            assert [(s["label"], s["index"]) for s in b["special"]] == [(s.label, s.index) for s in br.special_points]

            # the cycle plays by itself, its snap at FP_u drawn as a jump (no interpolation)
            page.wait_for_function("viewer.animator.time > 0", timeout=20_000)
            snap = next(i for i, f in enumerate(frames) if f.snap)
            page.evaluate(_seek_js((snap - 1) / 30))
            before = np.array(page.evaluate(_wheel_js()))
            page.evaluate(_seek_js((snap - 0.5) / 30))
            halfway = np.array(page.evaluate(_wheel_js()))
            page.evaluate(_seek_js(snap / 30))
            after = np.array(page.evaluate(_wheel_js()))
            assert np.linalg.norm(halfway - before) < 1e-3, "the cycle's snap is interpolated"
            assert np.linalg.norm(after - before) > 1e-2, "the cycle's snap does not move the gear"

            # show() at the fold: every node's transform = Pinocchio's forward kinematics there
            vals = page.evaluate(f"mlg.show('case_3.5kN_above', {fold})")
            mats = page.evaluate(_node_matrices_js())
            vm = pin.buildGeomFromUrdfString(gear.model, gear.description.xml, pin.GeometryType.VISUAL)
            vd, data = pin.GeometryData(vm), gear.model.createData()
            q = br.x[fold, : gear.nq]
            pin.forwardKinematics(gear.model, data, q)
            pin.updateGeometryPlacements(gear.model, data, vm, vd)
            assert len(mats) == len(vm.geometryObjects)
            for go in vm.geometryObjects:
                T = vd.oMg[vm.getGeometryId(go.name)].homogeneous @ np.diag(list(go.meshScale) + [1.0])
                M = np.array(mats[f"{gear.model.frames[go.parentFrame].name}/{go.name}"]).reshape(4, 4).T
                assert np.abs(M[:3, 3] - T[:3, 3]).max() < 1e-6, go.name          # m
                assert np.abs(M[:3, :3] - T[:3, :3]).max() < 1e-6, go.name
            assert vals["theta_ov"]["unit"] == "deg" and vals["M_act"]["unit"] == "kN*m"
            assert vals["theta_ov"]["value"] == pytest.approx(math.degrees(gear.overcentre_angle(q)), abs=1e-9)
            assert vals["M_act"]["value"] == pytest.approx(br.param_values("M_act")[fold] / 1e3, rel=1e-12)
            assert vals["F_u"]["value"] == pytest.approx(3.5) and vals["stability"] == "fold"
            assert page.inner_text("#mlg-theta_ov") == viewer.format_value(math.degrees(gear.overcentre_angle(q)))
            page.wait_for_timeout(300)
            shot_fold = os.path.join(ARTIFACTS, "viewer_branches_fold.png")
            page.screenshot(path=shot_fold)

            # a click on the diagram selects the nearest point: aim at a point of another branch
            # (its fold: a point inside the view the page opens on, around the folds)
            target = ("case_3.5kN_below", cases[1].branches["below"].points("LP")[0].index)
            xy = page.evaluate(
                "(() => { const d = document.getElementById('mlg-diagram'), L = d._fullLayout; "
                "const k = mlg.branches().findIndex(b => b.id === '%s'); "
                "const t = d.data.findIndex(tr => tr.customdata && tr.customdata.some(c => c && c[0] === k && c[1] === %d)); "
                "const tr = d.data[t], j = tr.customdata.findIndex(c => c && c[0] === k && c[1] === %d); "
                "const r = d.getBoundingClientRect(); "
                "return [r.left + L.xaxis._offset + L.xaxis.l2p(tr.x[j]), r.top + L.yaxis._offset + L.yaxis.l2p(tr.y[j])]; })()"
                % (target[0], target[1], target[1]))
            page.mouse.move(xy[0], xy[1])
            page.wait_for_timeout(200)          # plotly's hover is throttled: click what is hovered
            page.mouse.click(xy[0], xy[1])
            page.wait_for_function(f"mlg.current().id === '{target[0]}'", timeout=10_000)
            assert page.evaluate("mlg.current()")["index"] == target[1]

            # at the stop: the down-locked gear, F_u = 0, with the stop's reaction
            vals = page.evaluate("mlg.show('stop_0kN', 20)")         # M_act = 0: the last of linspace(lo, 0, 21)
            assert vals["theta_ov"]["value"] == pytest.approx(-10.0, abs=1e-9) and vals["M_act"]["value"] == 0
            assert vals["stop_reaction"]["value"] == pytest.approx(
                statics.stop_state(gear, gear.parameter_vector(F_u=0.0, M_act=0.0)).stop_reaction, rel=1e-9)
            assert vals["stop_reaction"]["unit"] == "N*m"
            page.mouse.move(5, 5)
            page.wait_for_timeout(300)
            shot_stop = os.path.join(ARTIFACTS, "viewer_branches_stop.png")
            page.screenshot(path=shot_stop)
        finally:
            browser.close()

    assert not [e for e in errors if "WebGL" in e or "Error" in e], errors
    assert all(u.startswith(("file:", "data:", "blob:", "about:")) for u in requests), \
        [u for u in requests if not u.startswith(("file:", "data:", "blob:", "about:"))]
    for shot in (shot_fold, shot_stop):
        img = Image.open(shot).convert("RGB")
        colours = img.getcolors(1 << 20)
        assert colours is not None and len(colours) > 50, "blank page (WebGL failed?)"
    rgb = np.asarray(Image.open(shot_fold).convert("RGB")).astype(int)[:, : int(0.55 * 1400)]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    green = (g > 120) & (r < 90) & (b < 90)        # the spring's tube (#1FA830)
    assert green.sum() > 80, f"the spring is hardly visible ({green.sum()} px)"


def test_the_first_point_shown_stays_shown_however_slow_the_page_loads(chromium, branch_page_file, gear):
    """A branch point shown the moment the page is ready is not overwritten later: meshcat's
    ``create_command`` applied every scene command in a ``fetch()`` callback, so on a loaded
    machine the page's script ran before the scene existed and the recorded initial transforms,
    arriving afterwards, put the gear back on the stop under the point shown (test_viewer_hover
    failed so, 2 runs in 3 on an idle machine).  Here every fetch() is held back 0.5 s, as a loaded
    machine does: the scene is built before the page's script runs, so nothing is waiting."""
    import pinocchio as pin
    from playwright.sync_api import sync_playwright
    path, cases, _ = branch_page_file
    br = cases[1].branches["above"]
    fold = br.points("LP")[0].index
    errors = []
    with _deadline(120), sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=FLAGS, timeout=30_000)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 800})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.add_init_script("(() => { const f = window.fetch.bind(window); window.fetch = (...a) => "
                                 "new Promise(r => setTimeout(() => r(f(...a)), 500)); })()")
            page.goto("file://" + path, timeout=60_000)
            page.wait_for_function("window.mlg && window.mlg.ready", timeout=60_000, polling=10)
            page.evaluate(f"mlg.show('case_3.5kN_above', {fold})")
            page.wait_for_timeout(1500)
            mats = page.evaluate(_node_matrices_js())
        finally:
            browser.close()
    assert not errors, errors
    vm = pin.buildGeomFromUrdfString(gear.model, gear.description.xml, pin.GeometryType.VISUAL)
    vd, data = pin.GeometryData(vm), gear.model.createData()
    pin.forwardKinematics(gear.model, data, br.x[fold, : gear.nq])
    pin.updateGeometryPlacements(gear.model, data, vm, vd)
    assert len(mats) == len(vm.geometryObjects)
    for go in vm.geometryObjects:
        M = np.array(mats[f"{gear.model.frames[go.parentFrame].name}/{go.name}"]).reshape(4, 4).T
        assert np.abs(M[:3, 3] - vd.oMg[vm.getGeometryId(go.name)].translation).max() < 1e-6, go.name
