"""A geometry sample classes its lock and cusp on the predicted structural angle
(``SampleEvaluator._structural_angle_estimate``): checked against the same samples solved on the
sample's own structural angle, found by ``analysis.branches.structural_angle`` (brentq on the
straight side-stay), with the estimate turned off.
"""
import math

import numpy as np
import pytest

from mlg_pin import Gear
from mlg_pin.analysis.branches import structural_angle
from mlg_pin.studies import evaluate
from mlg_pin.studies.evaluate import COLUMNS, SampleEvaluator, make_job

#: geometry tolerances (examples/tolerance_spec.toml's, as +-3 sigma) and the spring's stiffness
LAWS = {"delta_A_x": 2e-4, "delta_A_y": 1e-3, "delta_B_x": 2e-4, "delta_B_y": 2e-4, "l4": 2e-4, "l5": 2e-4,
        "m4": 0.02, "k": 60.0}
OUTPUTS = ["critical_unlock_force", "critical_unlock_angle", "initial_overcentre_angle"]


@pytest.fixture(scope="module")
def setup():
    gear = Gear.load()
    ev = SampleEvaluator(make_job(gear, list(LAWS), OUTPUTS))
    rng = np.random.default_rng(7)
    nominal = ev.p0[ev.idx]
    samples = [nominal + rng.normal(size=len(LAWS)) * np.array(list(LAWS.values())) / 3 * [
        1.0, 1.0, 1.0, 1.0, 1.0, 1.0, nominal[6], 1.0] for _ in range(6)]
    return gear, ev, samples


def rows(ev, samples):
    ev._prev = None
    out = [ev.evaluate(v) for v in samples]
    assert all(why == "" for _, why in out), [why for _, why in out]
    return np.array([row for row, _ in out])


def test_the_predicted_structural_angle_gives_the_rows_of_the_solved_one(setup, monkeypatch):
    gear, ev, samples = setup
    fast = rows(ev, samples)
    estimates = [ev._structural_angle_estimate(None, v - ev.p0[ev.idx]) for v in samples]   # (m: unread)
    # the estimate off: every sample solves its theta_s (margin 0) before its lock and cusp
    monkeypatch.setattr(SampleEvaluator, "_structural_angle_estimate",
                        lambda self, m, dv: (self._structural_angle(m, dv), 0.0))
    slow = rows(ev, samples)
    out = [COLUMNS.index(c) for c in OUTPUTS]
    assert np.array_equal(fast[:, out], slow[:, out])          # the same states, to the bit
    assert np.isnan(fast[:, COLUMNS.index("structural_angle")]).all()     # only estimated: not reported
    for v, ts in zip(samples, slow[:, COLUMNS.index("structural_angle")]):
        p = ev.p0.copy()
        p[ev.idx] = v
        assert ts == pytest.approx(structural_angle(gear.at(p)), abs=1e-9)
    # and the prediction is within its margin of the solved angle, far inside the states' clearance
    for (t, margin), ts, lock_angle in zip(estimates, slow[:, COLUMNS.index("structural_angle")],
                                           slow[:, COLUMNS.index("initial_overcentre_angle")]):
        assert abs(t - ts) < 0.1 * margin
        assert lock_angle < -ts - margin


def test_a_state_within_the_margin_solves_the_structural_angle(setup, monkeypatch):
    gear, ev, samples = setup
    # a margin wider than the lock's clearance (~33 deg): every sample falls back to its solved
    # theta_s, and reports it
    monkeypatch.setattr(evaluate, "ESTIMATE_MARGIN", math.radians(40.0))
    got = rows(ev, samples[:2])
    ts = got[:, COLUMNS.index("structural_angle")]
    assert np.isfinite(ts).all()
    for v, t in zip(samples[:2], ts):
        p = ev.p0.copy()
        p[ev.idx] = v
        assert t == pytest.approx(structural_angle(gear.at(p)), abs=1e-9)
