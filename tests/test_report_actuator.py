"""Issue 19, finding 6: the report answers "is my actuator enough?" (``mlg analyze --actuator``),
defines its terms, and names FP_u and D2 as the two ends of one snap.

The actuator's answer is played with ``unlock.unlock_case``; here it is checked against numbers
found another way: the snap against a brute-force scan of the equilibria M_act(theta_ov) at that
force (no continuation), the region against the fold/cusp structure (cold cusp solves and the
locked band's edges), the margin against a cold cusp solve."""
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from mlg_pin.analysis.branches import structural_angle
from mlg_pin.analysis.unlock import critical_unlock, locked_region_edges
from mlg_pin.report import analyze as A
from mlg_pin.report import markdown as MD
from mlg_pin.app.actuator import actuator_answer
from mlg_pin.report.actuator import REGION_WORDS, parse_actuator_force

MLG = [sys.executable, "-m", "mlg_pin.cli"]
DEG = math.pi / 180


@pytest.fixture(scope="module")
def structure(gear):
    """The fold/cusp structure of the bundled gear, each number from its own cold solve."""
    above = critical_unlock(gear).critical_unlock_force
    below = critical_unlock(gear, side="below").critical_unlock_force
    edges = locked_region_edges(gear)
    return dict(above_cusp=above, below_cusp=below, above_edge=edges["above"], below_edge=edges["below"])


def _answer(gear, structure, force):
    return actuator_answer(gear, force, structure["above_cusp"], (structure["below_edge"], structure["above_edge"]))


def _moment(gear, force):
    """M_act (N*m) that holds the gear in equilibrium at theta_ov (rad) under F_u = force: the
    equilibria at that force, point by point (one static solve each, no continuation)."""
    p = gear.parameter_vector(F_u=force, M_act=0.0)
    iM = gear.roles.retraction_moment.index
    return lambda th: float(gear.static_state(float(th), p, free="M_act")[1][iM])


def test_the_snap_of_a_4kN_actuator_is_the_first_moment_maximum_of_a_brute_force_scan(gear, structure):
    """At 4 kN (between the locked band and F_uc) the retraction snaps: at the first local
    maximum of M_act(theta_ov) above over-centre (FP_u^1), onto the next equilibrium at the same
    moment further up."""
    a = _answer(gear, structure, 4000.0)
    assert a.region == "above_incomplete" and not a.enough
    assert len(a.snaps) == 1 and a.snaps[0]["fold"] == "FP_u^1"
    snap = a.snaps[0]

    M = _moment(gear, 4000.0)
    ts = structural_angle(gear)
    grid = np.arange(ts + 1 * DEG, 100 * DEG, 0.5 * DEG)
    m = np.array([M(t) for t in grid])
    i = next(k for k in range(1, len(m) - 1) if m[k - 1] < m[k] > m[k + 1])   # the first maximum
    best = minimize_scalar(lambda t: -M(t), bounds=(grid[i - 1], grid[i + 1]), method="bounded",
                           options=dict(xatol=1e-7))
    M_fold, th_fold = -best.fun, best.x
    assert snap["retraction_moment_Nm"] == pytest.approx(M_fold, rel=1e-5)
    assert snap["from_overcentre_angle_deg"] == pytest.approx(math.degrees(th_fold), abs=0.05)
    # where it lands: the next theta_ov up where the same moment holds the gear again
    j = next(k for k in range(i + 1, len(m)) if m[k] > M_fold)
    land = brentq(lambda t: M(t) - M_fold, grid[j - 1], grid[j], xtol=1e-9)
    assert snap["to_overcentre_angle_deg"] == pytest.approx(math.degrees(land), abs=0.05)
    # and the margin is against the cold cusp solve, in kN and percent
    assert a.margin == pytest.approx(4000.0 - structure["above_cusp"], abs=1e-6)
    assert a.margin_percent == pytest.approx(100 * (4000.0 / structure["above_cusp"] - 1), abs=1e-9)
    assert -400 < a.margin < -250                     # F_uc = 4.318 kN on the bundled gear


def test_above_the_critical_force_the_scan_has_no_fold_and_the_answer_no_snap(gear, structure):
    """4.5 kN > F_uc: M_act(theta_ov) rises monotonically over the above piece (no fold: the
    cusp is passed) and the answer is 'enough' with a positive margin."""
    a = _answer(gear, structure, 4500.0)
    assert a.region == "above_unlocked" and a.enough and not a.snaps
    assert a.margin == pytest.approx(4500.0 - structure["above_cusp"], abs=1e-6) and a.margin > 0
    M = _moment(gear, 4500.0)
    ts = structural_angle(gear)
    m = np.array([M(t) for t in np.arange(ts + 1 * DEG, 100 * DEG, 1.0 * DEG)])
    assert np.all(np.diff(m) > 0)


@pytest.mark.parametrize("fraction_of", [("above_unlocked", 1.15, "above_cusp"),
                                         ("locked", 0.5, ("below_edge", "above_edge")),
                                         ("below_incomplete", 0.5, ("below_cusp", "below_edge")),
                                         ("below_unlocked", 0.5, "below_cusp")])
def test_the_region_of_an_actuator_is_that_of_the_fold_and_cusp_structure(gear, structure, fraction_of):
    """The region played by the schedule is the one the cusps and the locked band's edges (cold
    solves) put that force in."""
    region, f, where = fraction_of
    force = (f * structure[where] if isinstance(where, str)
             else structure[where[0]] + f * (structure[where[1]] - structure[where[0]]))
    a = _answer(gear, structure, force)
    assert a.region == region, (force, a.region)
    assert REGION_WORDS[a.region] in a.as_dict()["region_words"]
    assert a.enough == (force >= structure["above_cusp"])


def test_bad_actuator_values_are_one_line_before_any_work(tmp_path, capsys):
    """In-process (``cli.main``: the parser refuses it, exit 2, one stderr line), plus one real
    process for the exit code a shell sees."""
    from mlg_pin.cli import main
    for bad, needle in (("4", "has no unit"), ("4kN/m", "not a force"), ("nan", "not a number"),
                        ("=-3kN", "negative"), ("4lbf", "unknown unit"), ("1e12N", "beyond")):
        out = tmp_path / "out"
        argv = ["analyze", "--out", str(out), "--quiet"]
        argv += [f"--actuator{bad}"] if bad.startswith("=") else ["--actuator", bad]
        with pytest.raises(SystemExit) as exc:
            main(argv)
        lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert exc.value.code == 2 and len(lines) == 1, (bad, lines)
        assert lines[0].startswith("mlg: error: argument --actuator") and needle in lines[0], (bad, lines)
        assert not out.exists()                    # refused before any work
    r = subprocess.run(MLG + ["analyze", "--out", str(tmp_path / "o2"), "--actuator", "4"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "has no unit" in r.stderr
    assert not (tmp_path / "o2").exists()
    assert parse_actuator_force("4kN") == 4000.0 and parse_actuator_force("3500N") == 3500.0


def _summary_with(gear, structure, forces):
    from test_report_honest import fake_summary
    s = fake_summary(gear)
    s["actuators"] = [_answer(gear, structure, F).as_dict() for F in forces]
    return s


def test_the_report_opens_with_the_actuator_and_defines_its_terms(gear, structure):
    s = _summary_with(gear, structure, (4000.0, 5000.0))
    text = MD.report_markdown(s, None, {}, None)
    first = text.split("\n## ")[1]
    assert first.startswith("Your actuator")
    assert re.search(r"\| 4 \| \*\*above over-centre, incompletely unlocked\*\* \| yes, at FP_u\^1: M_act = "
                     r"3\.45\d kN·m", first), first
    assert re.search(r"\| 5 \| \*\*above over-centre, completely unlocked\*\* \| no \| \+0\.68\d / \+15\.\d", first)
    assert "-0.318 / -7.4" in first
    # the glossary: one line each for the symbols and the five regions
    terms = text.split("## Terms", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in terms.splitlines() if ln.startswith("- **")]
    for word in ("F_u", "M_act", "theta_ov", "theta1", *REGION_WORDS.values()):
        assert sum(ln.startswith(f"- **{word}**") for ln in lines) == 1, word
    # summary.json: the numbers, with units in the keys
    js = s["actuators"][0]
    for key in ("region", "enough", "margin_to_critical_unlock_force_N", "margin_to_critical_unlock_force_percent",
                "snaps", "unlocked_overcentre_angle_deg"):
        assert key in js
    assert js["snaps"][0]["fold"] == "FP_u^1" and "retraction_moment_Nm" in js["snaps"][0]


def test_FP_u_and_D2_are_named_as_the_two_ends_of_one_snap(gear):
    """The cycle table gave D2 at theta_ov = -86.49 deg and the text the snap at FP_u (87.44 deg)
    with no word between them: one snap, its start (the fold, above over-centre) and where it would
    land without the stops (below), at the same moment, in one sign convention."""
    from mlg_pin.analysis.cycle import retraction_cycle
    cyc = retraction_cycle(gear)
    fu, d2 = cyc.fold_up, cyc.positions["D2"]
    assert d2.retraction_moment == pytest.approx(fu.retraction_moment, rel=1e-12)     # one moment
    assert fu.theta_ov > 0 > d2.theta_ov                                               # two points
    # the snap lands at the equilibrium below over-centre at that moment: a brute-force root
    M = _moment(gear, 0.0)
    land = brentq(lambda t: M(t) - fu.retraction_moment, -100 * DEG, -60 * DEG, xtol=1e-10)
    assert math.degrees(d2.theta_ov) == pytest.approx(math.degrees(land), abs=0.01)

    from test_report_honest import fake_summary      # the report's input, with the real cycle
    fs = fake_summary(gear)
    fs["cycle"] = {k: v.as_dict() for k, v in cyc.positions.items()}
    fs["cycle_fold_up"] = A.fold_position(fu, "FP_u")
    fs["cycle_stop"] = dict(cyc.stop.as_dict(), name="on the stops after the extension snap at FP_u")
    text = MD.report_markdown(fs, None, {}, None)
    sec = text.split("## Retraction cycle positions", 1)[1]
    rows = {ln.split("|")[1].strip(): ln for ln in sec.splitlines() if ln.startswith("| ") and "---" not in ln}
    assert "FP_u" in rows and "D2" in rows and "stop" in rows
    assert f"{math.degrees(fu.theta_ov):.2f}" in rows["FP_u"] and f"{math.degrees(d2.theta_ov):.2f}" in rows["D2"]
    assert "without the stops" in rows["D2"]
    para = next(ln for ln in sec.splitlines() if ln.startswith("Extension:"))
    assert "two ends" in para and "same angle convention" in para
    assert f"{math.degrees(d2.theta_ov):.2f} deg" in para and f"{math.degrees(fu.theta_ov):.2f} deg" in para


def test_mlg_analyze_actuator_end_to_end(tmp_path):
    """The one run of the command (exact model only, no viewer): the report opens with the
    actuators, summary.json has them under ``actuators``, the rest of the summary's keys as before."""
    out = tmp_path / "out"
    r = subprocess.run(MLG + ["analyze", "--out", str(out), "--no-paper-model", "--no-viewer", "--quiet",
                              "--actuator", "4kN", "--actuator", "5000N"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    s = json.load(open(out / "summary.json"))
    acts = s["actuators"]
    assert [a["unlock_force_N"] for a in acts] == [4000.0, 5000.0]
    assert [a["region"] for a in acts] == ["above_incomplete", "above_unlocked"]
    for a in acts:
        assert a["margin_to_critical_unlock_force_N"] == pytest.approx(
            a["unlock_force_N"] - s["critical_unlock_force_N"], abs=1e-6)
    text = open(out / "report.md").read()
    assert text.split("\n## ")[1].startswith("Your actuator")
    assert "actuator F_u = 4 kN: not enough" in r.stdout and "actuator F_u = 5 kN: enough" in r.stdout


def test_a_force_that_cannot_be_traced_is_said_not_a_lost_report(gear, monkeypatch, capsys):
    """An actuator force whose unlock case fails (an edited gear with no quasi-static path) is a
    row with the reason; the other forces and the report stand."""
    from types import SimpleNamespace

    from mlg_pin.errors import NoEquilibriumError
    from mlg_pin.app import actuator as ACT

    real = ACT.actuator_answer

    def flaky(model, force, *a, **k):
        if force == 1234.0:
            raise NoEquilibriumError("no stable equilibrium to snap to (test)")
        return real(model, force, *a, **k)
    monkeypatch.setattr(ACT, "actuator_answer", flaky)
    from mlg_pin.analysis.branches import lock
    p0 = gear.parameter_vector(F_u=0.0, M_act=0.0)
    ts = structural_angle(gear)
    an = SimpleNamespace(cusps={"above": SimpleNamespace(critical_unlock_force=4318.1)},   # an Analysis' fields
                         edges={"below": 1599.1, "above": 3005.6}, lock_p=p0, structural_angle=ts,
                         lock_x=lock(gear, p0, ts)[0])
    answers = ACT.answers_for(gear, an, (1234.0, 5000.0))
    assert "no stable equilibrium" in answers[0]["failure"] and answers[1]["region"] == "above_unlocked"
    text = "\n".join(MD.actuator_markdown(answers))
    assert "not traced: no stable equilibrium" in text and "5 kN: enough" in text
