"""The analysis commands of ``mlg``: analyze and trace, on the bundled gear and on an edited
copy, and their one-line errors."""
import json
import os
import subprocess
import sys

import pytest

from mlg_pin import bundled_urdf
from continuation import Branch

MLG = [sys.executable, "-m", "mlg_pin.cli"]


def run(*args, cwd=None):
    return subprocess.run(MLG + list(args), capture_output=True, text=True, timeout=300, cwd=cwd)


def _lp_moments(stem):
    br = Branch.load(stem)
    return sorted(sp.p["M_act"] for sp in br.points("LP"))


@pytest.fixture(scope="module")
def moved_H(tmp_path_factory):
    """A copy of the gear whose lock-link attachment H on the strut sits 1 % further along OB
    (a changed length of the lock-link loop)."""
    xml = open(bundled_urdf()).read()
    old = '<link2 link="strut" xyz="-0.1132 0.0222 0.2739" rpy="0 0 0"/>'
    assert old in xml
    new = '<link2 link="strut" xyz="%.6f %.6f %.6f" rpy="0 0 0"/>' % tuple(1.01 * v for v in (-0.1132, 0.0222, 0.2739))
    path = tmp_path_factory.mktemp("gear") / "moved_H.urdf"
    path.write_text(xml.replace(old, new))
    return str(path)


TRACE_3P5 = ("trace", "--param", "M_act", "--set", "F_u=3.5kN", "--min=-20kN*m", "--max", "30kN*m")


@pytest.fixture(scope="module")
def bundled_trace(shared_once):
    """(returncode, stdout, stderr, branch stem) of `mlg trace` of the bundled gear at F_u = 3.5 kN:
    one run read by both trace tests (the one on an edited copy compares its folds with these)."""
    def build(d):
        stem = str(d / "b")
        r = run(*TRACE_3P5, "--out", stem)
        return [r.returncode, r.stdout, r.stderr, stem]
    return shared_once("bundled_trace_3p5kN", build)


def test_trace_writes_a_reloadable_branch_with_the_folds(bundled_trace):
    rc, stdout, stderr, stem = bundled_trace
    assert rc == 0, stderr
    assert "LP at M_act" in stdout
    assert len(_lp_moments(stem)) == 2                      # incompletely unlocked: two folds


def test_trace_on_an_edited_urdf_moves_the_folds(tmp_path, moved_H, bundled_trace):
    rc, _, _, a = bundled_trace
    assert rc == 0
    b = str(tmp_path / "b")
    r = run("trace", "--urdf", moved_H, *TRACE_3P5[1:], "--out", b)
    assert r.returncode == 0, r.stderr
    ma, mb = _lp_moments(a), _lp_moments(b)
    assert ma and mb and abs(ma[0] - mb[0]) > 1.0


@pytest.mark.parametrize("args,needle", [
    (("trace", "--param", "kk"), "unknown parameter 'kk'"),
    (("trace", "--param", "M_act", "--min", "5", "--max", "1"), "--min must be below --max"),
    (("trace", "--param", "M_act", "--theta-ov", "179"), "do not close"),
    (("trace", "--param", "M_act", "--set", "F_u=3.5kN/m"), "'F_u' is in N, not N/m"),
    (("analyze", "--urdf", "/nonexistent.urdf", "--out", "x"), "cannot read URDF"),
    (("optimize", "--urdf", "/nonexistent.urdf", "--out", "x"), "cannot read URDF"),
])
def test_bad_input_is_one_line_and_nonzero(args, needle, tmp_path):
    r = run(*args, cwd=tmp_path)
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_analyze_of_the_exact_model_writes_summary_report_figures_and_branches(analyze_over_an_old_run):
    # one real `mlg analyze --no-paper-model --no-viewer --quiet`, shared with test_outputs
    # (tests/conftest.py): it ran over an old run's files, which must not change what it writes
    rc, stdout, stderr, out = analyze_over_an_old_run
    assert rc == 0, stderr
    assert "down-locked (on the stops)" in stdout and "critical unlock force" in stdout
    s = json.load(open(os.path.join(out, "summary.json")))
    for key in ("structural_angle_deg", "initial_overcentre_angle_deg", "critical_unlock_force_N",
                "critical_unlock_angle_deg", "cases", "table2", "paper"):
        assert key in s
    assert [c["region"] for c in s["cases"]] == ["above_unlocked", "above_unlocked", "above_incomplete",
                                                 "locked", "below_incomplete", "below_unlocked"]
    for fig in ("cycle", "cases", "fold_loci", "regions", "table2", "hold_force"):
        assert os.path.getsize(os.path.join(out, f"{fig}.png")) > 10_000
    assert "![cycle](cycle.png)" in open(os.path.join(out, "report.md")).read()
    br = Branch.load(os.path.join(out, s["branches"][0]))
    assert len(br) > 10
    # nothing staged is left behind
    assert not [n for n in os.listdir(out) if n.startswith(".mlg-partial")]


def test_the_readmes_trace_in_l4_runs_to_the_edge_of_the_parameters_range(tmp_path):
    # `mlg trace --param l4` (README): the default bounds reach down to l4's declared minimum 0,
    # where the difference quotients of dF/dl4 reach past it; the branch must end there with
    # a stop reason (the model's range error is continuation's DomainError), not abort.
    import numpy as np
    import mlg_pin

    stem = str(tmp_path / "l4")
    r = run("trace", "--param", "l4", "--max", "0.35", "--out", stem)    # the default lower bound
    assert r.returncode == 0, r.stderr
    assert "outside" in r.stdout or "corrector failed" in r.stdout or "bound" in r.stdout
    br = Branch.load(stem)
    gear = mlg_pin.Gear.load()
    k = br.param_names.index("l4")
    assert br.p[:, k].min() < 0.05 and br.p[:, k].max() == pytest.approx(0.35)   # both ways from 0.3184 m
    for i in np.linspace(0, len(br.p) - 1, 7).astype(int):           # the points solve F = 0
        p = np.asarray(br.p[i], float)
        assert np.max(np.abs(gear.at(p).residual(br.x[i], p))) < 1e-6
