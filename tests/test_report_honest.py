"""Honest outputs: one sign convention for every change, the optimum's active bounds said, report.md
opening with the answers, the two stop states told apart, figures that explain their marks, and a
unit on every number.  Checked against independent facts: the forces a change is of, the KKT
classification of ``design.optimization.kkt``, the statics of the real gear, rendered geometry."""
from __future__ import annotations

import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from mlg_pin import paper
from mlg_pin.design.optimization import kkt, sensitivity_at
from mlg_pin.files import json_text
from mlg_pin.app.optimize import merge_optimization
from mlg_pin.report import analyze as A
from mlg_pin.report import markdown as M
from mlg_pin.report import figures as FIG
from mlg_pin.report import optimize as O
from mlg_pin.units import DEG

BOUNDS = np.array(paper.SPRING_BOUNDS, float)
VARS = ["k", "l_u", "s_l"]
# a gradient like the bundled gear's at its optimum (N per SI unit; rad per SI unit)
GRAD_F = (0.38, -6678.0, 30207.0)
GRAD_T = (-0.003 * DEG, 67.4 * DEG, -226.1 * DEG)


# ----------------------------------------------------------------------------- a result to print
def _fake_kkt(design):
    ev = SimpleNamespace(bounds=BOUNDS, variables=tuple(VARS),
                         scale=lambda d: (np.asarray(d, float) - BOUNDS[:, 0]) / (BOUNDS[:, 1] - BOUNDS[:, 0]))
    e = SimpleNamespace(design=np.asarray(design, float), grad_force=np.array(GRAD_F), grad_angle=np.array(GRAD_T))
    return kkt(ev, e)


def _row(design, F, theta=-49.54):
    k, lu, sl = design
    return dict(k_N_per_m=k, free_length_m=lu, s_l_m=sl, initial_overcentre_angle_deg=theta,
                critical_unlock_force_N=F, critical_unlock_angle_deg=62.0)


def make_result(design=(8000.0, 0.2, 0.1066), F_default=4318.0, F_opt=3523.0) -> dict:
    """An optimization.json in the layout ``run_optimize`` writes, without the 20 s of work."""
    kk = _fake_kkt(design)
    sens = {n: {f"tolerance_{u}": t, f"dF_uc_d{n}_N_per_{u}": g, f"dtheta_ov0_d{n}_deg_per_{u}": a / DEG,
                "force_change_for_tolerance_N": abs(g) * t, "angle_change_for_tolerance_deg": abs(a) * t / DEG}
            for n, u, t, g, a in zip(VARS, ("N_per_m", "m", "m"), (100.0, 1e-3, 1e-3), GRAD_F, GRAD_T)}
    return dict(
        model="bundled urdf/mlg.urdf", quick=True, variables=list(VARS),
        bounds=dict(k_N_per_m=list(BOUNDS[0]), free_length_m=list(BOUNDS[1]), s_l_m=list(BOUNDS[2])),
        target_initial_overcentre_angle_deg=-49.54, constraint_tolerance_deg=0.1,
        default=_row((6000.0, 0.34, 0.225), F_default), optimum=_row(design, F_opt),
        reduction_percent=100.0 * (F_opt / F_default - 1.0), model_evaluations=36, wall_time_s=1.0, evaluations={},
        gradient_single_start=dict(model_evaluations=16, wall_time_s=0.2), starts=[{}, {}],
        starts_spread_percent=1e-9, starts_succeeded=2, kkt=O.kkt_json(kk, VARS),
        baseline_ga=dict(_row((5418.0, 0.2027, 0.1578), 3599.0), model_evaluations=271, wall_time_s=4.0,
                         generations=8, population=18, message="", evaluations=dict(cusp_solves=50),
                         critical_unlock_force_at_target_N=3605.0),
        scan_best_critical_unlock_force_N=3557.0,
        scan=dict(grid=[5, 5], best=_row((6670.0, 0.2, 0.1278), 3557.0), feasible_nodes=20,
                  optimum_vs_scan_percent=100.0 * (F_opt / 3557.0 - 1.0)),
        tradeoff=[_row(design, F_opt)], tradeoff_infeasible_deg=[],
        lagrange_multiplier_N_per_deg=kk["multiplier"] * DEG, sensitivity=sens, paper=O.PAPER_TABLE3,
        paper_optimum_in_model=None, paper_lu_sl_with_k_from_constraint=None, total_wall_time_s=10.0, figures={})


def _print(fn, *args, capsys):
    fn(*args)
    return capsys.readouterr().out


# ----------------------------------------------------------------------------- 1. signs
#: a change as every output writes it: "-18.4 % vs the default (18.4 % less force)"
CHANGE = re.compile(r"([+-]\d+(?:\.\d+)?) % vs [^(]*\((\d+(?:\.\d+)?) % (less|more) force\)")


def test_the_json_changes_are_optimum_over_default_minus_one():
    """summary.json's paper block, optimization.json's: negative = less force, as the forces say."""
    s = json.loads(json_text(paper.summary_block()))
    drop = s["critical_unlock_force_N"] - s["optimum"]["critical_unlock_force_N"]
    assert s["optimum"]["reduction_percent"] < 0 < drop
    assert s["optimum"]["reduction_percent"] == pytest.approx(
        100 * (s["optimum"]["critical_unlock_force_N"] / s["critical_unlock_force_N"] - 1), abs=0.05)  # paper: 1 %
    t3 = json.loads(json_text(O.PAPER_TABLE3))
    assert t3["reduction_percent"] == pytest.approx(
        100 * (t3["optimum"]["critical_unlock_force_N"] / t3["default"]["critical_unlock_force_N"] - 1), abs=0.05)


@pytest.mark.parametrize("F_opt", [3523.0, 4500.0])
def test_every_printed_change_has_the_sign_of_the_forces(F_opt, capsys):
    r = make_result(F_opt=F_opt)
    s = dict(wall_time_s=1.0, initial_overcentre_angle_deg=-49.54, critical_unlock_force_N=4318.0,
             critical_unlock_angle_deg=64.29, cases=[dict(unlock_force_N=0.0, region="below_unlocked")],
             optimization={k: r[k] for k in ("default", "optimum", "reduction_percent")})
    texts = {"mlg optimize": _print(O.print_optimization, r, capsys=capsys),
             "mlg analyze": _print(A.print_summary, s, "out", capsys=capsys),
             "report.md": M.optimization_markdown(r), "docs": O.markdown_report(r)}
    ours = 100 * (F_opt / 4318.0 - 1)
    for where, text in texts.items():
        found = CHANGE.findall(text)
        assert found, where
        for signed, size, word in found:
            assert (float(signed) < 0) == (word == "less"), (where, signed, word)
            assert abs(float(signed)) == pytest.approx(float(size), abs=0.051)
        assert any(float(v) == pytest.approx(ours, abs=0.051) for v, _, _ in found), where
        # the old "(-18.4 % less)": a negative reduction that reads as more force
        assert not re.search(r"-\d+(?:\.\d+)? % less", text), where


# ----------------------------------------------------------------------------- 2. bounds
NAMED_BOUND = re.compile(r"(\w+) = [\d.]+ (?:kN/m|m) \(its (lower|upper) bound\)")


@pytest.mark.parametrize("design", [
    (8000.0, 0.2, 0.1066),                                       # the bundled gear's optimum: k up, l_u down
    (8000.0 - 6000.0 * 1e-7, 0.2 + 0.3 * 1e-7, 0.1066),          # within the tolerance of both
    (8000.0 - 6000.0 * 1e-5, 0.2 + 0.3 * 1e-5, 0.1066),          # just off both
    (5000.0, 0.3, 0.05),                                         # s_l on its lower bound only
])
def test_the_active_bounds_are_named_exactly_when_the_optimum_is_on_them(design, capsys):
    kk = _fake_kkt(design)          # the optimizer's own KKT classification, an independent reading
    active = {(n, "lower") for n in kk["active_lower"]} | {(n, "upper") for n in kk["active_upper"]}
    r = make_result(design)
    for where, text in (("mlg optimize", _print(O.print_optimization, r, capsys=capsys)),
                        ("report.md", M.optimization_markdown(r)), ("docs", O.markdown_report(r))):
        assert set(NAMED_BOUND.findall(text)) == active, where
        if not active:
            assert "No design bound is active" in text, where
    if active == {("k", "upper"), ("l_u", "lower")}:
        text = O.bounds_text(r)
        # the bound is what stops it: moving each outward lowers F_uc (reduced gradient < 0 outward)
        assert "not the lock, stop it" in text and "freer bound would give a lower F_uc" in text
        gains = re.findall(r"([+-][\d.]+) N per (kN/m|mm) that the (\w+) bound is (raised|lowered)", text)
        assert {(u, n, d) for _, u, n, d in gains} == {("kN/m", "k", "raised"), ("mm", "l_u", "lowered")}
        assert all(float(g) < 0 for g, *_ in gains)
        rg = r["kkt"]["reduced_gradient"]
        assert float(gains[0][0]) == pytest.approx(rg["k_N_per_N_per_m"] * 1e3, rel=2e-3)


# ----------------------------------------------------------------------------- 3, 4. report.md
def _stop_states(gear):
    """The down-locked state (M_act = 0) and the cycle's stop state after the extension snap (at
    FP_u's moment), from the real statics."""
    p0 = gear.parameter_vector(F_u=0.0, M_act=0.0)
    M_fp = 2386.87
    st0, st1 = gear.stop_state(p0), gear.stop_state(gear.parameter_vector(F_u=0.0, M_act=M_fp))
    stop = dict(name="on the stops after the extension snap at FP_u",
                theta1_deg=math.degrees(gear.retraction_angle(st1.x)),
                overcentre_angle_deg=math.degrees(gear.overcentre_angle(st1.x)), retraction_moment_Nm=M_fp,
                unlock_force_N=0.0, stop_reaction_Nm=st1.stop_reaction)
    return A.down_locked(gear, st0), stop


def fake_summary(gear, gear_id=None) -> dict:
    """A summary in the layout ``run_analyze`` writes (numbers like the bundled gear's)."""
    dl, stop = _stop_states(gear)
    regions = ["above_unlocked", "above_unlocked", "above_incomplete", "locked", "below_incomplete", "below_unlocked"]
    hold = [dict(parameter=n, parameter_unit=u, limit_points=[],
                 linear_fit=dict(slope=sl, slope_unit=f"N per {u}", intercept_N=0.0, r_squared=r2))
            for n, u, sl, r2 in (("k", "N/m", 0.4018, 1.0), ("l_u", "m", -7603.0, 1.0), ("s_l", "m", 12810.0, 0.9944))]
    pos = lambda name, t1, th, M, F: dict(name=name, theta1_deg=t1, overcentre_angle_deg=th,  # noqa: E731
                                          retraction_moment_Nm=M, unlock_force_N=F)
    s = dict(model="exact", gear=gear_id or A.gear_identity(gear), structural_angle_deg=16.66,
             overcentre_angle_at_theta1_zero_deg=19.98, initial_overcentre_angle_deg=-49.54,
             initial_lock_stiffness_Nm_per_rad=272.9, critical_unlock_force_N=4318.1, critical_unlock_angle_deg=64.29,
             critical_unlock_moment_Nm=3078.6, critical_unlock_operating_angle_deg=37.97,
             locked_region_N=dict(lower=1599.1, upper=3005.6),
             region_boundaries_N=dict(above_cusp=4318.1, above_edge=3005.6, below_edge=1599.1, below_cusp=733.7),
             cases=[dict(unlock_force_N=F, region=r) for F, r in zip(paper.CASE_FORCES, regions)],
             cycle=dict(D1=pos("D1", 0.293, -49.54, 0.0, 0.0),
                        D1_on_stops=dict(pos("D1 on stops", dl["theta1_deg"], -10.0, 0.0, 0.0),
                                         stop_reaction_Nm=dl["stop_reaction_Nm"])),
             cycle_fold_up=pos("FP_u", 3.70, 87.44, stop["retraction_moment_Nm"], 0.0), cycle_stop=stop,
             table2=[dict(k_N_per_m=k, free_length_m=lu, s_l_m=sl, critical_unlock_force_N=F,
                          critical_unlock_angle_deg=a)
                     for (k, lu, sl), F, a in zip(paper.TABLE2, (772.0, 1413.0, 2503.0), (55.9, 58.0, 61.2))],
             hold_force=hold, down_locked=dl, paper=paper.summary_block(), wall_time_s=1.0)
    return s


def _section(text, title):
    head = text.split(f"## {title}", 1)[1]
    return head.split("\n## ", 1)[0]


def test_report_opens_with_the_answers_in_units_then_the_differences(gear):
    s = fake_summary(gear)
    text = M.report_markdown(s, None, {"cycle": "cycle.png"}, None)
    first = text.split("\n## ", 2)
    assert first[1].startswith("Answers")
    ans = _section(text, "Answers")
    assert "4.318 kN" in ans and "64.29 deg" in ans and "-49.54 deg" in ans
    for F, region in zip(paper.CASE_FORCES, (c["region"] for c in s["cases"])):
        assert re.search(rf"\| {F / 1e3:g} \| \*\*{region.replace('_', ', ')}\*\*", ans), F
    diff = _section(text, "Where the paper differs")
    assert "docs/paper-comparison.md" in diff
    assert "33.6 deg" in diff and "64.29 deg" in diff           # the cusp angle
    assert "limit point" in diff and "s_l" in diff              # Fig. 11's missing limit points
    assert "-45 deg" in diff and "-49.54 deg" in diff           # the lock ability
    assert text.index("## Answers") < text.index("## Where the paper differs") < text.index("## Paper vs ours")
    assert "N/unit" not in text and "N per N/m" in text


def test_the_title_names_the_gear_analysed(gear, tmp_path):
    with open(gear.description.path) as f:
        src = f.read()
    other = tmp_path / "my_gear.urdf"
    other.write_text(re.sub(r'<robot name="[^"]*"', '<robot name="my_gear"', src, count=1))
    from mlg_pin import Gear
    gid = A.gear_identity(Gear.load(str(other)))
    assert gid["robot_name"] == "my_gear" and gid["urdf_file"] == "my_gear.urdf" and not gid["bundled"]
    title = M.report_markdown(fake_summary(gear, gid), None, {}, None).splitlines()[0]
    assert "my_gear" in title and "bundled" not in title
    assert A.gear_identity(gear)["bundled"]


def test_mlg_optimize_puts_its_answer_into_the_answers(gear, tmp_path):
    (tmp_path / "summary.json").write_text(json_text(fake_summary(gear)))
    (tmp_path / "report.md").write_text(M.report_markdown(fake_summary(gear), None, {}, None))
    assert merge_optimization(str(tmp_path), make_result())
    text = (tmp_path / "report.md").read_text()
    ans = _section(text, "Answers")
    assert "F_uc = 3.523 kN" in ans and "(its upper bound)" in ans and "not run" not in ans
    assert text.count("<!-- BEGIN optimization -->") == 1


def test_the_two_stop_reactions_are_labelled_with_their_states(gear, capsys):
    """167.9 N*m (down-locked, M_act = 0) and 166.9 N*m (after the extension snap, at FP_u's
    moment) are two states of the real gear: each is printed with its M_act and theta1."""
    s = fake_summary(gear)
    dl, stp = s["down_locked"], s["cycle_stop"]
    assert dl["retraction_moment_Nm"] == 0.0 and dl["unlock_force_N"] == 0.0
    assert abs(dl["stop_reaction_Nm"] - stp["stop_reaction_Nm"]) > 0.5          # different states
    text = M.report_markdown(s, None, {}, None)
    down = re.search(r"Down-locked on the stops\*\* \(M_act = 0 kN·m, F_u = 0 kN\): theta1 = [\d.]+ deg, "
                     r"theta_ov = -10.00 deg, stop reaction \*\*([\d.]+) N·m", text)
    assert down and float(down.group(1)) == pytest.approx(dl["stop_reaction_Nm"], abs=0.05)
    after = re.search(r"still at FP_u's moment: M_act = ([\d.]+) kN·m, F_u = 0.000 kN, theta1 = [\d.]+ deg, "
                      r"theta_ov = -10.00 deg, stop reaction ([\d.]+) N·m", text)
    assert after and float(after.group(1)) == pytest.approx(stp["retraction_moment_Nm"] / 1e3, abs=5e-4)
    assert float(after.group(2)) == pytest.approx(stp["stop_reaction_Nm"], abs=0.05)
    out = _print(A.print_summary, s, "out", capsys=capsys)
    line = next(ln for ln in out.splitlines() if "down-locked" in ln)
    assert "M_act = 0 N*m, F_u = 0 N" in line and f"{dl['stop_reaction_Nm']:.1f} N*m" in line


# ----------------------------------------------------------------------------- 6. units
UNIT = re.compile(r"(?:^|_)(N|Nm|m|deg|rad|s|percent|N_per_m|N_per_N_per_m|N_per_rad|N_per_deg|deg_per_m|"
                  r"deg_per_N_per_m|Nm_or_N|m_or_rad|mixed_SI|N_per_bound_span)$")
DIMENSIONLESS = {"r_squared", "relative_residual"}


def _unitless(d, path="", said=False):
    """Numbers whose unit nothing says: not their key, not a ``<key>_unit`` / ``parameter_unit``
    sibling, not the key of the dict or list they are in (``said``)."""
    bad = []
    if isinstance(d, dict):
        for k, v in d.items():
            ok = said or bool(UNIT.search(k)) or k in DIMENSIONLESS or f"{k}_unit" in d or (
                k in ("value", "values") and "parameter_unit" in d)
            if isinstance(v, (dict, list)):
                bad += _unitless(v, f"{path}.{k}", ok)
            elif isinstance(v, (int, float)) and not isinstance(v, bool) and not ok:
                bad.append(f"{path}.{k}")
    elif isinstance(d, list):
        for v in d:
            if isinstance(v, (dict, list)):
                bad += _unitless(v, path + "[]", said)
            elif isinstance(v, (int, float)) and not said:
                bad.append(path + "[]")
    return bad


def test_json_numbers_say_their_unit(gear):
    from mlg_pin.analysis.spring_study import HoldCurve
    kk = O.kkt_json(_fake_kkt((8000.0, 0.2, 0.1066)), VARS)
    ev = SimpleNamespace(variables=tuple(VARS))
    e = SimpleNamespace(grad_force=np.array(GRAD_F), grad_angle=np.array(GRAD_T))
    sens = sensitivity_at(ev, e)
    hc = HoldCurve("k", np.linspace(2e3, 8e3, 5), np.linspace(700, 3000, 5), [(5e3, 2e3)], None, (0.4, -140.0, 1.0))
    hold = A.hold_json(hc, gear)
    dl = A.down_locked(gear, gear.stop_state(gear.parameter_vector(F_u=0.0, M_act=0.0)))
    cu_sens = A.sensitivity_json({"k": 0.65, "l_u": -9204.0, "s_l": 21048.0}, gear)
    for name, d in (("kkt", kk), ("sensitivity", sens), ("hold_force", hold), ("down_locked", dl),
                    ("critical_unlock_force_sensitivity", cu_sens)):
        assert _unitless(d) == [], name
    # the units named are the URDF's: N per (the parameter's SI unit)
    for n in ("k", "l_u", "s_l"):
        u = gear.description.parameters[n].si_unit
        assert f"{n}_N_per_{u.replace('/', '_per_')}" in cu_sens
    assert hold["linear_fit"]["slope_unit"] == "N per N/m" and hold["parameter_unit"] == "N/m"
    # the residual's two groups are the whole residual (the 2-norm splits by rows)
    assert math.hypot(dl["force_residual_norm_Nm_or_N"], dl["closure_residual_norm_m_or_rad"]) == pytest.approx(
        dl["residual_norm_mixed_SI"], rel=1e-9, abs=1e-18)


# ----------------------------------------------------------------------------- 5. figures
@pytest.fixture
def captured(monkeypatch):
    """The figures a function draws, kept open instead of written."""
    figs = []
    monkeypatch.setattr(FIG, "_save", lambda fig, path: figs.append(fig))
    monkeypatch.setattr(O, "save_figure", lambda fig, path, **kw: figs.append(fig))
    yield figs
    import matplotlib.pyplot as plt
    for f in figs:
        plt.close(f)


@pytest.fixture(scope="module")
def branch_6kN():
    from mlg_pin import Gear
    from mlg_pin.analysis.branches import retracted_angle, structural_angle, trace_moment_branch
    g = Gear.load()
    p = g.parameter_vector(F_u=6000.0, M_act=0.0)
    return g, trace_moment_branch(g, p, 45 * DEG, structural_angle(g), retracted_angle(g, p) + 5 * DEG)


def test_branches_are_drawn_along_the_equilibria_not_as_chords(branch_6kN):
    """The dense curve (Hermite in arclength with the branch's tangents) keeps every computed
    point, reads theta_ov as the model does, and stays on the equilibria: its states' residual is
    far below that of the straight chords between the points (which drew the kinks)."""
    g, br = branch_6kN
    k = br.param_names.index(str(br.param))
    *xs, M, th, _ = FIG.dense_branch(br, *br.x.T, br.p[:, k], br.observables["theta_ov"])
    X = np.column_stack(xs)
    per = FIG.PER_STEP
    assert np.allclose(X[::per], br.x) and np.allclose(M[::per], br.p[:, k])
    for i in range(0, len(X), 7):
        assert th[i] == pytest.approx(g.overcentre_angle(X[i]), abs=1e-9)
    mid = np.arange(len(br) - 1) * per + per // 2
    res_dense, res_chord = [], []
    for j, i in enumerate(mid):
        p = br.p[j].copy()
        p[k] = M[i]
        res_dense.append(np.linalg.norm(g.residual(X[i], p)))
        pc = br.p[j].copy()
        pc[k] = 0.5 * (br.p[j, k] + br.p[j + 1, k])
        res_chord.append(np.linalg.norm(g.residual(0.5 * (br.x[j] + br.x[j + 1]), pc)))
    assert np.median(res_dense) < np.median(res_chord) / 20


def test_dense_theta_ov_is_exact_with_more_unknowns_than_points():
    """The paper model has 33 unknowns and branches of ~40 points: theta_ov (a difference of two
    unknowns) is still read with its exact derivative along the tangents."""
    s = np.linspace(0.0, 1.0, 9)
    rng = np.random.default_rng(0)
    A_, B_ = rng.normal(size=(2, 40))
    z = np.outer(np.sin(s), A_) + np.outer(s ** 2, B_)           # 9 points of a curve in R^40
    t = np.outer(np.cos(s), A_) + np.outer(2 * s, B_)             # its exact tangents d z / d s
    q = z[:, 5] - z[:, 7]
    c, _ = FIG._linear_map(z, t, q)
    assert t @ c == pytest.approx(t[:, 5] - t[:, 7], abs=1e-9)
    assert FIG._linear_map(z, t, np.sin(z[:, 5])) is None            # not linear: no invented derivative


def test_cases_figure_explains_lines_markers_backgrounds(gear, captured):
    from mlg_pin.analysis.branches import structural_angle
    from mlg_pin.analysis.unlock import unlock_case
    th_s = structural_angle(gear)
    case = unlock_case(gear, 2500.0, theta_s=th_s)
    assert "locked" in case.branches
    FIG.cases_figure([case], "x.png", "exact model", theta_s=th_s)
    texts = [t.get_text() for lg in captured[0].legends for t in lg.get_texts()]
    from mlg_pin.report.actuator import REGION_WORDS
    # plain words (issue 19 finding 7): was "stable (solid)", "FP: fold", "end of the traced branch",
    # "locked branch", "region locked (panel background)"
    for needle in ("solid: stable", "dashed: unstable", "FP$_u^1$ / FP$_u^2$: the folds", "branch drawn up to here",
                   "locked: $F_u$ leaves the links", f"panel background: {REGION_WORDS[case.region]}"):
        assert any(needle in t for t in texts), needle
    t1 = [math.degrees(sp.observables["theta1"]) for sp in case.branches["above"].points("EP")]
    assert any(f"{round(v, 1):g} deg" in " ".join(texts) for v in t1)


def test_cycle_legend_leaves_the_data_visible(gear, captured):
    from mlg_pin.analysis.cycle import retraction_cycle
    cyc = retraction_cycle(gear, 6000.0)
    FIG.cycle_figure(cyc, "x.png", "exact model")
    fig = captured[0]
    ax = fig.axes[0]
    fig.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    assert legend.y1 < ax.get_window_extent().y0          # wholly below the axes: D4 is no longer hidden
    labels = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert f"stop reaction {cyc.stop.stop_reaction:.1f} N·m" in labels and "snap at FP$_u$ onto the stops" in labels


def test_locked_region_edge_labels_are_not_struck_through(gear, captured):
    from mlg_pin.analysis.unlock import fold_locus, locked_region_edges, unlock_case
    case = unlock_case(gear, 3500.0)
    locus = fold_locus(gear, case.branches["above"].points("LP")[0])
    edges = locked_region_edges(gear)
    FIG.fold_loci_figure({"above": locus}, {}, edges, "x.png", "exact model")
    fig = captured[0]
    a1 = fig.axes[0]
    fig.canvas.draw()
    Mx, Fx, _, _ = FIG.dense_branch(locus, locus.param_values("M_act") / 1e3, locus.param_values("F_u") / 1e3,
                                    locus.observables["theta_ov"])
    pts = a1.transData.transform(np.column_stack([Mx, Fx]))
    labels = [t for t in a1.texts if "locked-region edge" in t.get_text()]
    assert len(labels) == 2
    for t in labels:
        bb = t.get_window_extent()
        inside = (pts[:, 0] >= bb.x0) & (pts[:, 0] <= bb.x1) & (pts[:, 1] >= bb.y0) & (pts[:, 1] <= bb.y1)
        assert not inside.any(), t.get_text()


def test_hold_force_figure_says_what_it_holds(captured):
    from mlg_pin.analysis.spring_study import HoldCurve
    curves = [HoldCurve(n, np.linspace(lo, hi, 5), np.linspace(700, 3000, 5), [], None, None)
              for n, (lo, hi) in zip(VARS, paper.SPRING_BOUNDS)]
    FIG.hold_force_figure(curves, "x.png", "exact model")
    title = captured[0]._suptitle.get_text()
    assert "exact model" in title and r"$\theta_{ov}$ = 0 deg" in title and "$M_{act}$ = 0" in title


def test_optimization_figures_mark_scan_best_and_bounds_with_units(tmp_path, captured):
    import matplotlib.colors as mc
    r = make_result()
    r["tradeoff"] = [_row((7854.0, 0.2, 0.05), 1858.0, -30.0), _row((8000.0, 0.2, 0.1066), 3523.0, -49.54)]
    scan = SimpleNamespace(free_length=np.linspace(0.2, 0.5, 3), lower_attachment=np.linspace(0.05, 0.4, 3),
                           force=np.full((3, 3), 3600.0),
                           best=SimpleNamespace(design=np.array([6670.0, 0.2, 0.1278])))
    O.write_figures(str(tmp_path), r, scan, SimpleNamespace(design=np.array([8000.0, 0.2, 0.1066])), None)
    opt_fig, trade = captured
    line = next(ln for ax in opt_fig.axes for ln in ax.lines if ln.get_label() == "scan best")
    edge = mc.to_rgb(line.get_markeredgecolor())
    assert edge != (1.0, 1.0, 1.0)                       # not white on white
    ylabels = [ax.get_ylabel() for ax in trade.axes]
    assert any("kN/m" in y for y in ylabels) and any("(m)" in y for y in ylabels)
    assert not any("kN/m" in y and "(m)" in y for y in ylabels)

    def hlines(ax):
        return {round(float(ln.get_ydata()[0]), 6) for ln in ax.lines
                if len(set(np.ravel(ln.get_ydata()))) == 1 and len(ln.get_ydata()) == 2}
    k_ax = next(ax for ax in trade.axes if "kN/m" in ax.get_ylabel())
    len_ax = next(ax for ax in trade.axes if "(m)" in ax.get_ylabel())
    assert {2.0, 8.0} <= hlines(k_ax)                     # the k bounds, kN/m
    assert {0.2, 0.5, 0.05, 0.4} <= hlines(len_ax)        # the l_u and s_l bounds, m
