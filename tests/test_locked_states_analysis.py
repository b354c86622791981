"""The analyses per locked state (issue 22 item 3, ``mlg_pin.analysis.locks``), checked against
numbers that owe nothing to them:

* a two-lock planar gear: ``urdf/planar_overcentre.urdf`` turned through its whole stroke.  Its
  stay pivot A and leg pin B are placed so that B passes the line A-O (O the leg pivot) at
  theta1 = 90 deg: |AB| is 1.0 = la + lb at theta1 = 0 and at 180 deg, so the same knee stop
  locks the stay at both ends of the stroke, and the two locked states are mirror images in the
  line A-O: theta1_up = 180 deg - theta1_down exactly;
* the stop reaction against virtual work: the derivative of the potential energy along the
  one-degree-of-freedom path (central differences);
* the holding margin against bisection on the load factor of the stop reaction's sign;
* the main gear written with an explicit down-lock: the seeded walks give what the main gear's
  own analyses give.
"""
import math
import os

import numpy as np
import pytest

from mlg_pin import Gear, GearFileError, bundled_urdf
from mlg_pin.analysis import branches, locks
from mlg_pin.analysis.cusp import critical_unlock
from mlg_pin.model import statics
from mlg_pin.errors import InputError
from mlg_pin.model.description import parse_description

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEG = math.pi / 180.0
STOP = -6.0 * DEG                      # the toy's knee stop

TWO_LOCKS = ('<mlg:parameter name="leg_up" value="175" unit="deg"/>\n'
             '<mlg:parameter name="n" value="1" unit="1"/>\n'
             '<mlg:locked_state name="down_lock" stop="knee_stop" near="0" unlocks_toward="retraction"/>\n'
             '<mlg:locked_state name="up_lock" stop="knee_stop" near="leg_up" unlocks_toward="extension"/>\n')


def _toy(gravity="0 -9.81 0"):
    with open(os.path.join(ROOT, "urdf", "planar_overcentre.urdf")) as f:
        xml = f.read()
    xml = xml.replace('<mlg:gravity xyz="0 -9.81 0"/>', f'<mlg:gravity xyz="{gravity}" load_factor="n"/>')
    return Gear(parse_description(xml.replace("</robot>", TWO_LOCKS + "</robot>"), "<two-lock toy>"))


@pytest.fixture(scope="module")
def toy():
    return _toy()


@pytest.fixture(scope="module")
def lifted():
    """The toy with gravity reversed: at the up-lock it pulls the knee off the stop, so the
    holding margin is finite."""
    return _toy("0 9.81 0")


def test_the_two_locked_states_are_the_two_ends_of_the_stroke(toy):
    p = toy.defaults
    down, up = (locks.locked_stop_state(toy, p, n) for n in ("down_lock", "up_lock"))
    assert (down.locked_state, up.locked_state) == ("down_lock", "up_lock")
    for s in (down, up):
        assert toy.overcentre_angle(s.stop.x) == pytest.approx(STOP, abs=1e-12)
    assert 0.0 < down.theta1 < 5 * DEG
    # the mirror image in the line A-O: theta1_up = 180 deg - theta1_down
    assert up.theta1 == pytest.approx(math.pi - down.theta1, rel=1e-10)
    # the default is the first lock-link locked state
    assert locks.locked_stop_state(toy, p).locked_state == "down_lock"
    assert {round(toy.retraction_angle(q) / DEG, 6) for q in locks.stop_crossings(toy, STOP)} == \
        {round(down.theta1 / DEG, 6), round(up.theta1 / DEG, 6)}


def _virtual_work_reaction(model, state, p, h=1e-5):
    """dV/dtheta_ov along the one-degree-of-freedom path through the locked state (central
    differences of the potential energy): the moment the stop must supply to hold it there."""
    q0 = state.stop.x[: model.nq]
    V = [model.potential_energy(model.assemble(STOP + s, seed=q0), p) for s in (-h, h)]
    return (V[1] - V[0]) / (2 * h)


@pytest.mark.parametrize("name", ["down_lock", "up_lock"])
@pytest.mark.parametrize("n", [0.0, 1.0, 2.5])
def test_the_stop_reaction_is_virtual_work(toy, name, n):
    p = toy.parameter_vector(n=n)
    s = locks.locked_stop_state(toy, p, name)
    assert s.stop.stop_reaction == pytest.approx(_virtual_work_reaction(toy, s, p), rel=1e-6)
    assert s.stop.in_contact


def _bisect_margin(model, name, lo=0.0, hi=3.0, tol=1e-12):
    """The load factor at which the stop reaction changes sign, by bisection on its sign."""
    def reaction(n):
        return locks.locked_stop_state(model, model.parameter_vector(n=n), name).stop.stop_reaction
    assert reaction(lo) > 0 > reaction(hi)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reaction(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_the_holding_margin_is_where_the_stop_reaction_changes_sign(lifted):
    m = locks.holding_margin(lifted, locked_state="up_lock")
    assert (m.locked_state, m.limit) == ("up_lock", locks.STOP_REACTION_ZERO)
    assert m.load_factor == pytest.approx(_bisect_margin(lifted, "up_lock"), rel=1e-9)
    # below it the stop still presses, above it the links have lifted off
    for n, pressing in ((0.999 * m.load_factor, True), (1.001 * m.load_factor, False)):
        st = locks.locked_stop_state(lifted, lifted.parameter_vector(n=n), "up_lock").stop
        assert st.in_contact is pressing


def test_a_lock_that_gravity_presses_holds_beyond_the_range(toy, lifted):
    m = locks.holding_margin(toy, locked_state="up_lock")
    assert (m.load_factor, m.limit, m.n_max) == (None, locks.HOLDS_BEYOND, 3.0)
    assert locks.locked_stop_state(toy, toy.parameter_vector(n=3.0), "up_lock").stop.stop_reaction > 0
    # a smaller range than the margin: it holds beyond that too
    finite = locks.holding_margin(lifted, locked_state="up_lock").load_factor
    short = locks.holding_margin(lifted, locked_state="up_lock", n_max=0.5 * finite)
    assert (short.load_factor, short.limit) == (None, locks.HOLDS_BEYOND)


def test_the_lock_ability_is_a_stable_equilibrium_without_the_stops(toy):
    la = locks.lock_ability(toy, locked_state="down_lock")
    assert la.locked_state == "down_lock" and la.initial_overcentre_angle < STOP
    # an equilibrium: the holding moment vanishes there, and rises through zero (stable)
    p = locks.loads_off(toy)
    r, _ = statics.holding_moment(toy, la.initial_overcentre_angle, p, seed=la.x[: toy.nq])
    assert abs(r) < 1e-8
    up = statics.holding_moment(toy, la.initial_overcentre_angle + 1e-4, p, seed=la.x[: toy.nq])[0]
    assert up > 0 and la.lock_stiffness == pytest.approx(up / 1e-4, rel=1e-3)


def test_the_up_lock_catch_has_no_lock_links():
    g = Gear.load()
    with pytest.raises(InputError, match="'up_lock' is the up-lock catch"):
        locks.locked_stop_state(g, g.defaults, "up_lock")
    with pytest.raises(GearFileError, match=r"no locked state 'up'"):
        locks.locked_stop_state(g, g.defaults, "up")
    with pytest.raises(InputError, match="the holding margin varies the gravity load factor"):
        locks.holding_margin(g)


# --- the main gear: its default lock is its implicit down-lock, unchanged -------------------------
@pytest.fixture(scope="module")
def explicit_main():
    """The main gear with its down-lock written out (near = 0): the seeded walks run on it."""
    with open(bundled_urdf()) as f:
        xml = f.read()
    extra = '<mlg:locked_state name="down_lock" stop="lock_link_stop" near="0" unlocks_toward="retraction"/>\n'
    return Gear(parse_description(xml.replace("</robot>", extra + "</robot>"), "<explicit>"))


def test_the_main_gear_default_lock_is_its_stop_state_bit_for_bit():
    g = Gear.load()
    p = locks.loads_off(g)
    s = locks.locked_stop_state(g, p)
    ref = statics.stop_state(g, p)
    assert s.locked_state == "down_lock"
    assert np.array_equal(s.stop.x, ref.x) and s.stop.stop_reaction == ref.stop_reaction


def test_an_explicit_down_lock_gives_the_main_gear_answers(explicit_main):
    g, ref = explicit_main, Gear.load()
    p = locks.loads_off(g)
    s = locks.locked_stop_state(g, p)
    r = statics.stop_state(ref, p)
    assert s.stop.stop_reaction == pytest.approx(r.stop_reaction, rel=1e-9)
    la = locks.lock_ability(g)
    lx, lp = branches.lock(ref, p, branches.structural_angle(ref))
    assert la.initial_overcentre_angle == pytest.approx(ref.overcentre_angle(lx), abs=1e-9)
    assert la.lock_stiffness == pytest.approx(ref.reduced_stiffness(lx, lp), rel=1e-6)
    cu, cref = locks.unlock_cusp(g), critical_unlock(ref, ref.defaults)
    assert cu.critical_unlock_force == pytest.approx(cref.critical_unlock_force, rel=1e-8)
    assert cu.critical_unlock_angle == pytest.approx(cref.critical_unlock_angle, abs=1e-8)
    assert cu.retraction_moment > 0                   # left by the retraction
    assert cu.locked_state == "down_lock" and la.locked_state == "down_lock" and s.locked_state == "down_lock"


# --- mlg analyze of a gear with two locked states -------------------------------------------------
def _check_summary(s, g):
    """summary.json's locked states against the analyses of ``analysis.locks`` run here."""
    assert s["locked_state"] == "down_lock" and list(s["locked_states"])[:2] == ["down_lock", "up_lock"]
    for name in ("down_lock", "up_lock"):
        d = s["locked_states"][name]
        ref = locks.locked_stop_state(g, locks.loads_off(g), name)
        assert d["locked"]["stop_reaction_Nm"] == pytest.approx(ref.stop.stop_reaction, rel=1e-12)
        assert d["locked"]["theta1_deg"] == pytest.approx(math.degrees(ref.theta1), rel=1e-12)
        assert d["unlocks_toward"] == ("retraction" if name == "down_lock" else "extension")
        assert "critical_unlock" in d or "critical_unlock" in d["not_found"]       # said either way
    assert "holding_margin" not in s["locked_states"]["down_lock"]                # left by the retraction
    hm = s["locked_states"]["up_lock"]["holding_margin"]
    assert hm["load_factor"] == pytest.approx(locks.holding_margin(g, locked_state="up_lock").load_factor, rel=1e-12)
    from test_report_honest import _unitless
    assert _unitless(s["locked_states"]) == []                  # every number says its unit
    return hm


def test_the_summary_and_the_report_name_each_locked_state(lifted):
    from mlg_pin.app.analyze import _locked_states_summary
    from mlg_pin.report.markdown import locked_states_markdown
    s = _locked_states_summary(lifted)
    hm = _check_summary(s, lifted)
    answers = locked_states_markdown(s)
    answers = answers[answers.index("## Answers"):]
    assert answers.index("**down_lock**") < answers.index("**up_lock**")
    assert f"holding margin n = {hm['load_factor']:.3f}" in answers


NLG = os.path.join(ROOT, "mlg_pin", "data", "nlg.urdf")


@pytest.mark.skipif(not os.path.exists(NLG), reason="the nose gear is the nlg branch's (merged at the end)")
def test_mlg_analyze_of_the_nose_gear_writes_both_locked_states(tmp_path):
    import json
    import subprocess
    import sys
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "mlg_pin.cli", "analyze", "--urdf", NLG, "--out", str(out), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    g = Gear.load(NLG)
    hm = _check_summary(s, g)
    # each lock's cusp on its own half of the stroke (the closed form's values: tests/test_nlg_closed_form.py)
    for name, half in (("down_lock", lambda t: t < 50.0), ("up_lock", lambda t: t > 50.0)):
        cu = locks.unlock_cusp(g, locked_state=name)
        assert half(math.degrees(g.retraction_angle(cu.x))) and cu.locked_state == name
        assert s["locked_states"][name]["critical_unlock"]["force_N"] == pytest.approx(cu.critical_unlock_force,
                                                                                        rel=1e-9)
    report = (out / "report.md").read_text()
    assert f"holding margin n = {hm['load_factor']:.3f}" in report[report.index("## Answers"):]
    assert "up_lock: on the stop at theta1 = " in r.stdout


@pytest.mark.parametrize("name", ["down_lock", "up_lock"])
def test_the_loads_that_empty_a_stop_are_where_its_reaction_changes_sign(toy, name):
    """F_u alone (M_act = 0) empties the stop where its reaction changes sign (against bisection
    on the sign); on this gear the stay is the lock, so the moment that leaves the lock presses
    it onto the stop: no moment alone empties it (its value None), at any size."""
    a = locks.answers(toy, None, name)
    assert a.locked_state.name == name and not set(a.failures) & {"stop", "release_unlock_force"}
    p0 = locks.loads_off(toy)

    def reaction(role, value):
        p = toy.parameter_vector(base=p0, **{role.name: value})
        return locks.locked_stop_state(toy, p, name).stop.stop_reaction

    F = toy.roles.unlock_force
    v = a.releases["unlock_force"].value
    lo, hi = 0.0, 2.0 * v                       # the reaction is positive at 0, negative past the release
    assert reaction(F, lo) > 0 > reaction(F, hi)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reaction(F, mid) > 0 else (lo, mid)
    assert v == pytest.approx(0.5 * (lo + hi), rel=1e-9)
    M, sign = toy.roles.retraction_moment, a.locked_state.moment_sign
    assert a.releases["retraction_moment"].value is None
    assert reaction(M, sign * 1e4) > reaction(M, 0.0) > 0


def test_an_explicit_down_lock_has_the_main_gear_regions(explicit_main):
    from mlg_pin.analysis.unlock import locked_region_edges
    g, ref = explicit_main, Gear.load()
    a = locks.answers(g)
    p = locks.loads_off(ref)
    ts = branches.structural_angle(ref)
    assert a.structural_angle == pytest.approx(ts, abs=1e-10)
    want = locked_region_edges(ref, p, ts)
    for side in ("above", "below"):
        assert a.edges[side] == pytest.approx(want[side], rel=1e-9)
        # an edge holds the straight side-stay at M_act = 0: the holding moment there is zero
        th = ts if side == "above" else -ts
        r, _ = statics.holding_moment(g, th, g.parameter_vector(base=p, F_u=a.edges[side]),
                                      seed=a.stop.stop.x[: g.nq])
        assert abs(r) < 1e-6 * a.edges[side]
    assert a.below_cusp.critical_unlock_force == pytest.approx(
        critical_unlock(ref, ref.defaults, side="below").critical_unlock_force, rel=1e-8)
    # in summary.json's layout every number says its unit
    from mlg_pin.report.analyze import locked_states_json
    from test_report_honest import _unitless
    d = locked_states_json(g, [a])
    assert list(d) == ["down_lock"] and _unitless(d) == []
    assert set(d["down_lock"]["region_boundaries_N"]) == {"above_cusp", "above_edge", "below_edge", "below_cusp"}


def test_a_trace_starts_at_the_end_of_the_stroke_of_its_locked_state(toy):
    from mlg_pin.analysis.trace import summary, trace
    p = toy.defaults
    kw = dict(max_steps=3, one_way=True, theta1_max=190 * DEG)
    up = trace(toy, "hinge_moment", -20 * DEG, p, locked_state="up_lock", **kw)
    down = trace(toy, "hinge_moment", -20 * DEG, p, **kw)
    # the same theta_ov, one assembly per end: mirror images in the line A-O
    t_up, t_down = (toy.retraction_angle(t.branch.x[0]) for t in (up, down))
    assert t_up == pytest.approx(math.pi - t_down, rel=1e-9) and t_down < 90 * DEG
    assert up.branch.metadata["traced"]["locked_state"] == "up_lock"
    assert "locked_state" not in down.branch.metadata["traced"]
    assert "at the end of the stroke of the locked state up_lock" in summary(toy, up)


def test_the_paper_unlock_cases_are_refused_for_a_gear_with_two_locks(tmp_path, toy):
    from mlg_pin.app.analyze import AnalyzeJob, run
    urdf = tmp_path / "two_locks.urdf"
    urdf.write_text(toy.description.xml)
    with pytest.raises(InputError, match=r"--actuator: .*several locked states of its lock links "
                                         r"\(down_lock, up_lock\)"):
        run(AnalyzeJob(str(tmp_path / "out"), urdf=str(urdf), actuators=(4000.0,), progress=False))
    assert not (tmp_path / "out" / "summary.json").exists()
