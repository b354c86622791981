"""``mlg analyze`` runs ``mlg check`` first, and runs the exact model alone where the paper's
formulation cannot be built or analysed.

A broken edit is refused in one line naming its cause within seconds, writing nothing; an edit
the paper model cannot follow still gets the exact model's outputs, with the reason said in the
summary, the report and the terminal.  The exact numbers are checked against the API solved
afresh on the same edited gear."""
import contextlib
import io
import json
import math
import re
import time

import numpy as np
import pytest

from mlg_pin import Gear, bundled_urdf
from mlg_pin.analysis.branches import lock, structural_angle
from mlg_pin.cli import main
from mlg_pin.errors import GearError, NoEquilibriumError
from mlg_pin.model import PaperModel, statics

XACRO = bundled_urdf() + ".xacro"
#: a softer pre-load: the exact gear still locks (near -19 deg), the paper's formulation does not
SOFT = {"l_u": "0.55"}


def analyze(capsys, out, *argv):
    t0 = time.perf_counter()
    rc = main(["analyze", "--out", str(out), "--quiet", *argv])
    o, e = capsys.readouterr()
    return rc, o, e, time.perf_counter() - t0


def _flip_lock_knee(tmp_path):
    """A copy of the bundled URDF with the lock-knee axis negated (as tests/test_check.py)."""
    text = open(bundled_urdf()).read()
    i = text.index('<joint name="lock_knee"')
    j = text.index("</joint>", i)
    m = re.search(r'<axis xyz="([^"]+)"', text[i:j])
    flipped = " ".join(repr(-float(v)) for v in m.group(1).split())
    path = tmp_path / "flip.urdf"
    path.write_text(text[:i] + text[i:j].replace(m.group(0), f'<axis xyz="{flipped}"') + text[j:])
    return ["--urdf", str(path)]


@pytest.mark.parametrize("edit,check,cause", [
    # l2 + l3 = 1.6575 m < |AB| = 1.90 m: the side-stay closes but is never straight
    (["--urdf", XACRO, "--arg", "l3=0.9"], "the side-stay straightens (structural angle)",
     "the lock links cannot let the side-stay straighten"),
    # free length 0.60 m: the spring no longer pulls the lock links below over-centre
    (["--urdf", XACRO, "--arg", "l_u=0.6"], "the spring locks (F_u = 0, M_act = 0)",
     "the spring does not lock this gear"),
    ("flip", "lock-knee axis vs the over-centre convention",
     "the lock-knee axis is flipped against the over-centre convention"),
])
def test_an_edit_mlg_check_fails_is_refused_in_one_line_before_any_work(tmp_path, capsys, edit, check, cause):
    argv = _flip_lock_knee(tmp_path) if edit == "flip" else edit
    out = tmp_path / "out"
    rc, o, e, elapsed = analyze(capsys, out, *argv)
    lines = e.strip().splitlines()
    assert rc == 2 and len(lines) == 1, e
    assert lines[0].startswith(f"mlg: error: the gear fails mlg check ({check}): ") and cause in lines[0], e
    assert elapsed < 10.0
    assert not (out / "summary.json").exists() and not out.exists()      # nothing written, not even DIR
    # the same cause is what ``mlg check`` itself ends with
    assert main(["check", *argv]) == 2
    assert cause in capsys.readouterr().err


@pytest.fixture(scope="module")
def soft(tmp_path_factory):
    """``mlg analyze`` of the bundled xacro with l_u = 0.55 m (the exact model only runs)."""
    out = tmp_path_factory.mktemp("soft") / "out"
    o, e = io.StringIO(), io.StringIO()          # module scope: no capsys, captured by hand
    with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
        rc = main(["analyze", "--out", str(out), "--quiet", "--urdf", XACRO,
                   *[f"--arg={k}={v}" for k, v in SOFT.items()]])
    return rc, o.getvalue(), e.getvalue(), out


def test_a_paper_model_without_a_lock_leaves_the_exact_models_outputs_with_the_reason(soft):
    rc, o, e, out = soft
    assert rc == 0, e
    # the independent fact behind the skip: the paper's formulation of this gear has no lock
    pm = PaperModel.load(XACRO, xacro_args=SOFT)
    p = pm.parameter_vector(F_u=0.0, M_act=0.0)
    with pytest.raises(NoEquilibriumError) as exc:
        lock(pm, p, structural_angle(pm))
    reason = " ".join(str(exc.value).split())
    s = json.load(open(out / "summary.json"))
    assert s["paper_model"] is None and s["paper_model_skipped"] == reason
    assert s["gear"]["xacro_args"] == SOFT
    # the terminal says so in one line; the report near the top, in one sentence
    assert [ln for ln in o.splitlines() if "paper model" in ln] == [f"  paper model: not run ({reason})"]
    report = (out / "report.md").read_text()
    head = report.split("## Answers", 1)[0]
    assert "**The paper model was not run**" in head and reason.rstrip(".") in head
    # the exact model's outputs are all there, and none of the paper model's
    for f in ("report.md", "viewer.html", "cycle.png", "cases.png", "fold_loci.png", "regions.png"):
        assert (out / f).stat().st_size > 0, f
    assert s["branches"] and all((out / f"{b}.json").exists() for b in s["branches"])
    assert not list(out.glob("paper_model_*"))


def test_the_skipped_runs_exact_numbers_are_the_edited_gears(soft):
    """Re-solved with the API on the same edited gear: the lock ability, the down-locked stop
    reaction, and the free length the run used."""
    rc, o, e, out = soft
    s = json.load(open(out / "summary.json"))
    gear = Gear.load(XACRO, xacro_args=SOFT)
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    assert p[gear.param_index("l_u")] == pytest.approx(0.55)
    x, _ = lock(gear, p, structural_angle(gear))
    assert np.linalg.norm(gear.residual(x, p)[gear.force_rows]) < 1e-6     # an equilibrium of the edited gear
    assert s["initial_overcentre_angle_deg"] == pytest.approx(math.degrees(gear.overcentre_angle(x)), abs=1e-6)
    assert s["initial_overcentre_angle_deg"] > -25.0          # the softer pre-load locks far less deep (bundled -49.5)
    stop = statics.stop_state(gear, p)
    assert s["down_locked"]["stop_reaction_Nm"] == pytest.approx(stop.stop_reaction, rel=1e-6)
    assert s["critical_unlock_force_N"] > 0.0


def test_a_paper_model_that_cannot_be_built_is_not_started(tmp_path, capsys, monkeypatch):
    """The strut's CG moved 10 mm along Y: the exact model takes it, the paper's formulation
    (strut CG at Y = 0 when theta1 = 0) refuses it at build, so its worker never starts."""
    text = open(bundled_urdf()).read()
    i = text.index('<link name="strut"')
    m = re.search(r'<origin xyz="(\S+) (\S+) (\S+)"', text[i:])
    assert float(m.group(2)) == 0.0
    moved = f'<origin xyz="{m.group(1)} 0.01 {m.group(3)}"'
    path = tmp_path / "cg.urdf"
    path.write_text(text[:i] + text[i:].replace(m.group(0), moved, 1))
    assert Gear.load(str(path)).description.links["strut"].com[1] == pytest.approx(0.01)
    with pytest.raises(GearError) as exc:
        PaperModel.load(str(path))
    reason = " ".join(str(exc.value).split())
    assert "strut CG at Y = 0" in reason
    from mlg_pin.app import analyze as driver
    started, real = [], driver.run_jobs

    def run_jobs(jobs, *a, **k):
        started.extend(jobs)
        return real(jobs, *a, **k)
    monkeypatch.setattr(driver, "run_jobs", run_jobs)
    out = tmp_path / "out"
    rc, o, e, _ = analyze(capsys, out, "--urdf", str(path), "--no-viewer")
    assert rc == 0, e
    assert started and {job.split()[0] for job in started} == {"exact"}      # no job of the paper model
    s = json.load(open(out / "summary.json"))
    assert s["paper_model"] is None and s["paper_model_skipped"] == reason
    assert f"  paper model: not run ({reason})" in o.splitlines()
    assert "**The paper model was not run**" in (out / "report.md").read_text().split("## Answers", 1)[0]
    assert not list(out.glob("paper_model_*"))
