"""The static viewer page: self-contained, animated (one track per link visual + the element
lines, snaps without interpolation), overlay text that matches the gear, atomic writes; and the
live viewer's server is started on localhost and killed by PID."""
import base64
import json
import math
import os
import re
import urllib.request

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from mlg_pin import viewer
from mlg_pin.viewer import SNAP_LABEL, ViewerFrame

XHTML = "http://www.w3.org/1999/xhtml"
LINKS = ("strut", "side_stay_upper", "side_stay_lower", "lock_link_lower", "lock_link_upper")


@pytest.fixture(scope="module")
def params(gear):
    return gear.parameter_vector(M_act=20000.0)


@pytest.fixture(scope="module")
def frames(gear, params):
    fr = viewer.unlock_sweep_frames(gear, params, n_before=12, n_after=3)
    assert any(f.snap for f in fr), "the unlock sweep at M_act = 20 kN*m should snap at FP_u"
    return fr


@pytest.fixture(scope="module")
def page(gear, frames, params):
    return viewer.build_static_html(gear, frames, fps=30, title="test sweep", p=params)


def _f2(v):
    s = f"{v:.2f}"
    return "0.00" if s == "-0.00" else s


def _commands(page):
    out = []
    # the scene commands, applied in order as the page is parsed (viewer.page._RecordingWindow)
    for b64 in re.findall(r'viewer\.handle_command_bytearray\(bytes\("([A-Za-z0-9+/=]+)"\)\)', page):
        out.append(umsgpack.unpackb(base64.b64decode(b64)))
    return out


def _keys(track):
    """A track's keys [{time, value}] (three.js's ``keys`` form) from its ``times`` and
    ``values`` (msgpack Float32Array extensions, as the page carries them)."""
    times = np.frombuffer(track["times"].data, "<f4")
    values = np.frombuffer(track["values"].data, "<f4").reshape(len(times), -1)
    return [{"time": float(t), "value": [float(x) for x in v]} for t, v in zip(times, values)]


def _frames_json(page):
    m = re.search(r"<script type='application/json' id='mlg-frames'>(.*?)</script>", page, re.S)
    assert m, "the page carries its frame table"
    return json.loads(m.group(1))


def test_page_is_self_contained(page):
    urls = set(re.findall(r"https?://[^\s\"'<>)\\]*", page))
    assert urls <= {XHTML}, f"network references in the page: {urls - {XHTML}}"
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "<script></script>", page, flags=re.S)
    assert markup.count("<script></script>") == 4          # viewer, commands, frame table, overlay
    assert not re.search(r"<[^>]*\b(src|href)\s*=", markup, re.I), "an HTML tag loads an external file"
    assert not re.search(r"""\b(src|href)\s*=\s*["'](?!data:)""", page), "a script loads an external file"
    literal_fetches = re.findall(r"""fetch\(\s*["']([^"']{0,30})""", page)
    assert all(f.startswith("data:") for f in literal_fetches)
    assert len(_commands(page)) > 10                           # the scene is inlined, not fetched
    assert "MeshCat.Viewer" in page and len(page) > 500_000   # three.js viewer inlined


def test_animation_has_a_track_per_link_visual_and_the_two_lines(gear, page, frames, params):
    cmds = _commands(page)
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    vm = pin.buildGeomFromUrdfString(gear.model, gear.description.xml, pin.GeometryType.VISUAL)
    expected = {f"/meshcat/gear/visuals/{gear.model.frames[go.parentFrame].name}/{go.name}"
                for go in vm.geometryObjects}
    expected |= {"/meshcat/gear/elements/lock_spring", "/meshcat/gear/elements/unlock_actuator"}
    assert set(clips) == expected
    for link in LINKS:
        assert any(p.startswith(f"/meshcat/gear/visuals/{link}/") for p in clips)
    n_snaps = sum(1 for i, f in enumerate(frames) if f.snap and i > 0)
    for path, clip in clips.items():
        tracks = {t["name"]: t for t in clip["tracks"]}
        assert {".position", ".quaternion", ".scale"} <= set(tracks)
        for t in tracks.values():
            assert len(_keys(t)) == len(frames) + n_snaps
        assert clip["fps"] == 30
    # the element line spans its end points at every frame: |scale.x| = element length
    scale = [k["value"][0] for k in
             _keys(next(t for t in clips["/meshcat/gear/elements/lock_spring"]["tracks"] if t["name"] == ".scale"))
             if float(k["time"]).is_integer()]
    lengths = [float(np.linalg.norm(np.subtract(*gear.element_points(f.q, params)["lock_spring"])))
               for f in frames]
    assert np.allclose(scale, lengths, rtol=1e-6)
    objects = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    # tubes with a radius, not 1-px lines (WebGL ignores a line's width)
    for name in ("lock_spring", "unlock_actuator"):
        obj = objects[f"/meshcat/gear/elements/{name}"]
        assert obj["object"]["type"] == "Mesh"
        assert obj["geometries"][0]["type"] == "CylinderGeometry" and obj["geometries"][0]["radiusTop"] >= 0.01


def test_a_snap_is_not_interpolated(page, frames):
    i = next(i for i, f in enumerate(frames) if f.snap)
    clip = {a["path"]: a["clip"] for a in
            next(c for c in _commands(page) if c["type"] == "set_animation")["animations"]}
    keys = _keys(next(t for t in clip["/meshcat/gear/visuals/strut/strut_0"]["tracks"]
                      if t["name"] == ".quaternion"))
    times = [k["time"] for k in keys]
    j = times.index(i)
    # the key just before the snap frame repeats the previous frame's pose
    assert times[j - 1] == pytest.approx(i - viewer.SNAP_TRANSITION_FRAMES)
    assert times[j - 2] == i - 1
    assert keys[j - 1]["value"] == keys[j - 2]["value"]
    assert not np.allclose(keys[j]["value"], keys[j - 1]["value"], atol=1e-3), "the snap moves the strut"
    assert frames[i].label == SNAP_LABEL


def test_overlay_shows_the_frame_values(gear, page, frames):
    data = _frames_json(page)
    assert data["fps"] == 30 and len(data["frames"]) == len(frames)
    for k in (0, len(frames) // 2, len(frames) - 1):
        t = data["frames"][k]
        q = frames[k].q
        assert t["theta_ov"] == _f2(math.degrees(gear.overcentre_angle(q)))
        assert t["theta1"] == _f2(math.degrees(gear.retraction_angle(q)))
        assert t["unlock_force"] == _f2(frames[k].unlock_force_N / 1e3)
        assert t["retraction_moment"] == _f2(frames[k].retraction_moment_Nm / 1e3)
    snap = next(i for i, f in enumerate(frames) if f.snap)
    assert data["frames"][snap]["label"] == SNAP_LABEL
    # before any script runs, the overlay already shows frame 0
    first = data["frames"][0]
    assert f"<span id='mlg-theta_ov'>{first['theta_ov']}</span> deg" in page
    assert f"<span id='mlg-retraction_moment'>{first['retraction_moment']}</span> kN&middot;m" in page
    assert "viewer.animator.time" in page and "<title>test sweep</title>" in page


def test_frame_text_of_a_known_configuration(gear):
    q = gear.assemble(theta_ov=math.radians(-7.5))
    fr = ViewerFrame(q, unlock_force_N=1234.0, retraction_moment_Nm=-5600.0, label="probe")
    t = viewer.frame_text(gear, fr)
    assert t == dict(theta1=_f2(math.degrees(gear.retraction_angle(q))), theta_ov="-7.50",
                     retraction_moment="-5.60", unlock_force="1.23", label="probe", snap=False)
    assert viewer.frame_text(gear, ViewerFrame(q, float("nan"), 0.0, snap=True))["unlock_force"] == "n/a"
    assert viewer.frame_text(gear, ViewerFrame(q, 0.0, 0.0, snap=True))["label"] == SNAP_LABEL


def test_theta_sweep_runs_from_the_stop_to_above_over_centre(gear):
    fr = viewer.theta_sweep_frames(gear, n=9, stop=math.radians(30.0))
    th = [gear.overcentre_angle(f.q) for f in fr]
    stop = gear.parameter_vector()[gear.param_index("stop_angle")]
    assert th[0] == pytest.approx(stop) and th[-1] == pytest.approx(math.radians(30.0))
    assert np.all(np.diff(th) > 0) and th[0] < 0 < th[-1]
    assert all(np.linalg.norm(gear.closure_error(f.q)) < 1e-9 for f in fr)


def test_written_page_replaces_the_old_one(gear, frames, params, tmp_path):
    out = tmp_path / "viewer.html"
    out.write_text("old")
    assert viewer.write_static_html(out, gear, frames[:3], p=params) == str(out)
    assert out.read_text().startswith("<!DOCTYPE html>")
    assert os.listdir(tmp_path) == ["viewer.html"]


@pytest.mark.parametrize("failing", ["fsync", "replace"])
@pytest.mark.parametrize("old", [True, False])
def test_a_failed_write_keeps_the_old_file_and_leaves_no_partial_file(gear, frames, params, tmp_path,
                                                                      monkeypatch, failing, old):
    out = tmp_path / "viewer.html"
    if old:
        out.write_text("old page")

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    from mlg_pin import files
    monkeypatch.setattr(files.os, failing, boom)
    with pytest.raises(OSError, match="No space left"):
        viewer.write_static_html(out, gear, frames[:3], p=params)
    monkeypatch.undo()
    if old:
        assert out.read_text() == "old page"
        assert os.listdir(tmp_path) == ["viewer.html"]
    else:
        assert os.listdir(tmp_path) == []


def test_bad_frames_are_refused(gear):
    from mlg_pin.errors import InputError
    with pytest.raises(InputError, match="no frames"):
        viewer.build_static_html(gear, [])
    q = gear.assemble(theta_ov=-0.1)
    with pytest.raises(InputError, match="fps"):
        viewer.build_static_html(gear, [ViewerFrame(q, 0.0, 0.0)], fps=0)


def test_live_viewer_serves_on_localhost_and_close_kills_the_server(gear, capsys):
    lv = viewer.LiveViewer(gear)
    pid = lv.pid
    try:
        assert lv.url.startswith("http://127.0.0.1:")
        assert lv.url in capsys.readouterr().out
        with urllib.request.urlopen(lv.url, timeout=10) as r:
            assert r.status == 200 and b"meshcat" in r.read().lower()
        q = gear.assemble(theta_ov=-0.1)
        lv.show(q)
        lv.play([ViewerFrame(q, 0.0, 0.0), ViewerFrame(q, 1.0, 0.0, snap=True)], fps=100)
        assert lv.running
    finally:
        lv.close()
    assert not lv.running
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    lv.close()                                   # twice is harmless


def test_unlock_sweep_snaps_at_the_fold_to_an_equilibrium_with_the_same_force(gear, frames, params):
    i = next(i for i, f in enumerate(frames) if f.snap)
    fold, snap = frames[i - 1], frames[i]
    assert fold.label == "fold FP_u" and snap.label == SNAP_LABEL
    f_before = [f.unlock_force_N for f in frames[:i]]
    assert max(f_before) == pytest.approx(fold.unlock_force_N, rel=1e-9)     # FP_u: the maximum
    assert snap.unlock_force_N == pytest.approx(fold.unlock_force_N, rel=1e-6)
    th_fold, th_snap = gear.overcentre_angle(fold.q), gear.overcentre_angle(snap.q)
    assert abs(th_snap - th_fold) > math.radians(20), "a snap is a jump"
    # the snapped state is an equilibrium at that force
    x, pp = gear.static_state(th_snap, params, free="F_u", seed=snap.q)
    assert pp[gear.param_index("F_u")] == pytest.approx(snap.unlock_force_N, rel=1e-6)
    assert all(f.retraction_moment_Nm == 20000.0 for f in frames)


def test_every_unlock_frame_is_an_equilibrium_at_its_force(gear, frames, params):
    # the frames are points of the branches analysis.cycle.follow traced, not a sweep of the
    # viewer's own: at each frame's theta_ov the static state needs exactly the frame's force
    for f in frames:
        _, pp = gear.static_state(gear.overcentre_angle(f.q), params, free="F_u", seed=f.q)
        assert pp[gear.param_index("F_u")] == pytest.approx(f.unlock_force_N, rel=1e-6, abs=1e-6)
    th = [gear.overcentre_angle(f.q) for f in frames]
    snap = next(i for i, f in enumerate(frames) if f.snap)
    assert th[0] == pytest.approx(gear.parameter_vector()[gear.param_index("stop_angle")], abs=1e-9)
    assert np.all(np.diff(th[:snap]) > 0), "theta_ov rises to the fold"


# ----------------------------------------------------------------------------- the branch page
from mlg_pin.viewer import branch_page  # noqa: E402


@pytest.fixture(scope="module")
def case35(gear):
    from mlg_pin.analysis.unlock import unlock_case
    return unlock_case(gear, 3500.0)


@pytest.fixture(scope="module")
def branch_html(gear, case35):
    return branch_page.build_branch_page(gear, branch_page.views_from_cases([case35]), None, title="probe")


def _payload(page):
    m = re.search(r"<script type='application/json' id='mlg-data'>(.*?)</script>", page, re.S)
    assert m, "the page carries its branch table"
    return json.loads(m.group(1).replace("<\\/", "</"))


def _arr(s, dtype):
    return np.frombuffer(base64.b64decode(s), dtype=dtype)


def test_branch_page_payload_is_the_branches_and_their_forward_kinematics(gear, case35, branch_html):
    d = _payload(branch_html)
    by = {b["id"]: b for b in d["branches"]}
    br = case35.branches["above"]
    b = by["case_3.5kN_above"]
    assert b["n"] == len(br) and b["parameter"] == "M_act" and b["group"] == "case"
    assert [(s["label"], s["index"]) for s in b["special"]] == [(s.label, s.index) for s in br.special_points]
    assert np.array_equal(_arr(b["data"]["M"], "<f8"), br.param_values("M_act"))
    assert np.array_equal(_arr(b["data"]["stability"], "<f8"), br.stability)
    assert np.allclose(_arr(b["data"]["theta_ov"], "<f8"), br.observables["theta_ov"], atol=1e-12)
    # the poses: Pinocchio's forward kinematics of the fold's state, node by node (float32)
    k = br.points("LP")[0].index
    poses = _arr(b["data"]["poses"], "<f4").reshape(b["n"], -1)[k]
    vm = pin.buildGeomFromUrdfString(gear.model, gear.description.xml, pin.GeometryType.VISUAL)
    vd = pin.GeometryData(vm)
    data = gear.model.createData()
    q = br.x[k, : gear.nq]
    pin.forwardKinematics(gear.model, data, q)
    pin.updateGeometryPlacements(gear.model, data, vm, vd)
    paths = ["/".join(n["path"][1:]) for n in d["nodes"]]
    for go in vm.geometryObjects:
        j = paths.index(f"gear/visuals/{gear.model.frames[go.parentFrame].name}/{go.name}")
        M = vd.oMg[vm.getGeometryId(go.name)]
        assert np.allclose(poses[7 * j:7 * j + 3], M.translation, atol=1e-6)
        assert np.allclose(pin.Quaternion(*np.roll(poses[7 * j + 3:7 * j + 7].astype(float), 1)).normalized()
                           .toRotationMatrix(), M.rotation, atol=1e-6)
    # the spring's tension: k (l - l_u) from its end points
    a, bb = gear.element_points(q, br.p[k])
    ends = gear.element_points(q, gear.parameter_vector(F_u=3500.0, M_act=br.param_values("M_act")[k]))
    L = np.linalg.norm(np.subtract(*ends["lock_spring"]))
    pv = gear.parameter_vector()
    t = _arr(b["data"]["tension"]["lock_spring"], "<f8")[k]
    assert t == pytest.approx(pv[gear.param_index("k")] * (L - pv[gear.param_index("l_u")]), rel=1e-9)
    assert d["stop_angle"] == pytest.approx(pv[gear.param_index("stop_angle")])


def test_branch_page_is_self_contained_and_inlines_plotly(branch_html):
    import plotly
    from mlg_pin.viewer import assets
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "<script></script>", branch_html, flags=re.S)
    assert not re.search(r"<[^>]*\b(src|href)\s*=", markup, re.I), "an HTML tag loads an external file"
    bundle = assets.plotly_js()
    assert bundle in branch_html
    # the partial bundle: the trace type the page draws, and the plotly.js of the plotly wheel
    assert 'moduleType:"trace",name:"scatter"' in bundle and len(bundle) < 1.5e6
    with open(os.path.join(os.path.dirname(plotly.__file__), "package_data", "plotly.min.js")) as f:
        full = f.read(200)
    version = re.compile(r"plotly\.js (?:\(basic - minified\) )?v(\d+\.\d+\.\d+)")
    assert version.search(bundle[:200]).group(1) == version.search(full).group(1)
    # every trace the page draws is a scatter (a shape's type is 'line', and a shape has no mode)
    assert set(re.findall(r"type: '(\w+)', mode", assets.static_text("branch_page.js"))) == {"scatter"}
    assert "MeshCat.Viewer" in branch_html and "window.mlg" in branch_html


def test_stop_view_rests_on_the_stop_with_the_stop_state_reaction(gear):
    from mlg_pin.analysis.unlock import unlock_case
    from mlg_pin.model import statics
    case = unlock_case(gear, 0.0)
    views = branch_page.stop_views(gear, branch_page.views_from_cases([case]))
    assert [v.id for v in views] == ["stop_0kN"]
    t = views[0].table
    stop = gear.parameter_vector()[gear.param_index("stop_angle")]
    assert all(gear.overcentre_angle(q) == pytest.approx(stop, abs=1e-9) for q in t["q"])
    assert np.all(t["stop_reaction"] >= 0)
    p = t["p"][0]
    assert t["stop_reaction"][0] == pytest.approx(statics.stop_state(gear, p).stop_reaction, rel=1e-9)


def test_the_cycle_views_name_the_force_the_cycle_unlocked_with(gear):
    from mlg_pin.analysis.cycle import retraction_cycle
    cyc = retraction_cycle(gear, 5500.0)
    views = {v.id: v for v in branch_page.cycle_views(cyc)}
    assert set(views) == {"cycle_retraction", "cycle_below_Fu0", "cycle_above_Fu0_extension"}
    assert views["cycle_retraction"].label == "cycle: retraction (F_u = 5.5 kN)"
    assert views["cycle_retraction"].branch is cyc.above_branch
    # the extension's snap at FP_u, at the fold's moment, from the fold's theta_ov
    (m, t0, t1), = views["cycle_above_Fu0_extension"].jumps
    assert m == cyc.fold_up.retraction_moment and t0 == cyc.fold_up.theta_ov and t1 < t0


def test_first_cycle_frame_is_a_state_the_stop_allows(gear):
    from mlg_pin.analysis.cycle import retraction_cycle
    cyc = retraction_cycle(gear, 6000.0)
    frames = viewer.cycle_frames(gear, cyc, per_stage=8)
    stop = gear.parameter_vector()[gear.param_index("stop_angle")]
    th = np.array([gear.overcentre_angle(f.q) for f in frames])
    assert th[0] >= stop - 1e-9 and th[0] == pytest.approx(stop, abs=1e-9)     # on the stop, not at D1
    assert np.all(th >= stop - 1e-9)
    assert any(f.snap for f in frames), "the extension's snap at FP_u is still there"


def _children_of_this_process():
    pid = os.getpid()
    kids = set()
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{task}/children") as f:
                kids |= {int(x) for x in f.read().split()}
        except FileNotFoundError:       # a thread that ended after the listing has no children
            pass
    return kids


def test_page_server_binds_localhost_only_and_leaves_nothing_behind():
    import socket
    import threading
    from mlg_pin.viewer.live import PageServer
    before_threads, before_kids = threading.active_count(), _children_of_this_process()
    with PageServer("<!DOCTYPE html><p>probe</p>") as srv:
        host, port = srv.address
        assert host == "127.0.0.1" and srv.url == f"http://127.0.0.1:{port}/"
        with urllib.request.urlopen(srv.url, timeout=10) as r:
            assert r.status == 200 and b"probe" in r.read()
        assert _children_of_this_process() == before_kids, "no server process"
    assert not srv.running and threading.active_count() == before_threads
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=2).close()


def test_mlg_view_of_a_branch_file_draws_on_the_bundled_gear_and_refuses_another_ones(gear, case35, tmp_path):
    import subprocess
    import sys
    br = case35.branches["above"]
    br.metadata = {**br.metadata, **gear.provenance()}
    stem = str(tmp_path / "case35")
    br.save(stem)
    g2, views = branch_page.gear_for_branch_files([stem + ".json"])
    assert g2.description.sha256 == gear.description.sha256 and views[0].branch.param == "M_act"
    # another (or an edited) gear: the recorded hash is not the gear's (the file it names is never read)
    br.metadata = {**br.metadata, "sha256": "0" * 64}
    br.save(str(tmp_path / "edited"))
    with pytest.raises(branch_page.BranchFileMismatch, match="was traced on another model file .* give its gear with --urdf"):
        branch_page.gear_for_branch_files([str(tmp_path / "edited")])
    r = subprocess.run([sys.executable, "-m", "mlg_pin.cli", "view", stem, "--no-block"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    m = re.search(r"mlg viewer: http://127\.0\.0\.1:(\d+)/", r.stdout)
    assert m, r.stdout


def test_every_static_file_of_the_pages_is_package_data():
    # the pages are built from mlg_pin/viewer/static/ (importlib.resources): a file the
    # package-data globs miss is absent from the wheel, and an installed mlg cannot build a page
    import fnmatch
    import tomllib
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "pyproject.toml"), "rb") as f:
        globs = tomllib.load(f)["tool"]["setuptools"]["package-data"]["mlg_pin"]
    static = os.path.join(root, "mlg_pin", "viewer", "static")
    names = sorted(os.listdir(static))
    assert {"page.html", "branch_page.html", "branch_page.js"} <= set(names)
    for name in names:
        assert any(fnmatch.fnmatch(f"viewer/static/{name}", g) for g in globs), name
