"""``mlg analyze``'s jobs: steps that wait for the steps they need, over a bounded number of
forked workers, and a failed step acted on in the steps' order."""
import os
import time

import pytest

from mlg_pin.analysis import study
from mlg_pin.app import analyze as driver
from mlg_pin.app.executor import RemoteTraceback, run_jobs
from mlg_pin.errors import GearError, NoEquilibriumError


def _span(name, *needs, tick=None):
    t0 = time.time()
    time.sleep(0.3)
    return dict(name=name, pid=os.getpid(), start=t0, end=time.time(), needs=needs)


def test_a_job_starts_once_its_needs_have_ended_and_gets_their_results():
    jobs = {"a": (_span, ("a",)), "b": (_span, ("b",)), "c": (_span, ("c",), ("a", "b")),
            "d": (_span, ("d",), ("c",))}
    r = run_jobs(jobs, workers=2)
    assert set(r) == set(jobs)
    assert [n["name"] for n in r["c"]["needs"]] == ["a", "b"] and r["c"]["needs"][0] == r["a"]
    assert r["d"]["needs"] == (r["c"],)
    assert r["c"]["start"] >= max(r["a"]["end"], r["b"]["end"])
    assert r["d"]["start"] >= r["c"]["end"]
    assert len({v["pid"] for v in r.values()}) == 4 and os.getpid() not in {v["pid"] for v in r.values()}


def test_at_most_workers_jobs_run_at_once():
    r = run_jobs({k: (_span, (k,)) for k in "abcd"}, workers=2)
    for t in [v["start"] + 0.05 for v in r.values()]:
        assert sum(v["start"] <= t < v["end"] for v in r.values()) <= 2


@pytest.mark.parametrize("jobs", [{"a": (_span, ("a",), ("nobody",))},
                                  {"a": (_span, ("a",), ("b",)), "b": (_span, ("b",), ("a",))}])
def test_needs_that_cannot_be_met_are_an_error_not_a_hang(jobs):
    t = time.monotonic()
    with pytest.raises(ValueError):
        run_jobs(jobs, workers=2)
    assert time.monotonic() - t < 5


def test_the_paper_models_gear_error_skips_it_any_other_error_is_raised():
    no_lock = NoEquilibriumError("no stable lock")
    assert driver.StepFailed(no_lock, "tb").outcome("paper") == driver.ModelRun("paper", driver.SKIPPED,
                                                                                  "no stable lock")
    with pytest.raises(NoEquilibriumError) as info:          # the exact model's is the run's error
        driver.StepFailed(no_lock, "the step's traceback").outcome("exact")
    assert isinstance(info.value.__cause__, RemoteTraceback) and "the step's traceback" in str(info.value.__cause__)
    with pytest.raises(ZeroDivisionError):                    # a bug in the paper model's step is one too
        driver.StepFailed(ZeroDivisionError("x"), "tb").outcome("paper")
    assert issubclass(NoEquilibriumError, GearError)


def test_the_jobs_cover_every_step_of_both_models_the_viewer_and_the_summaries():
    jobs = driver.analysis_jobs({"exact": None, "paper": None}, "/nowhere", viewer=True)
    steps = set(study.STEP_NEEDS)
    assert set(driver.START_ORDER) == steps and len(driver.START_ORDER) == len(steps)
    for name in ("exact", "paper"):
        assert {j.split()[1] for j in jobs if j.startswith(f"{name} ") and j != "exact viewer"} == steps
        assert set(jobs[name][2]) == {f"{name} {s}" for s in steps}          # the summary needs every step
    assert set(jobs["exact viewer"][2]) == {f"exact {s}" for s in steps}
    assert "paper viewer" not in jobs
    assert "exact viewer" not in driver.analysis_jobs({"exact": None}, "/nowhere", viewer=False)


def test_the_figures_fonts_are_loaded_once_in_the_parent_before_the_steps_fork(tmp_path, monkeypatch):
    """The steps' workers inherit the fonts and mathtext's parser (each loaded its own)."""
    calls = []

    class Forked(Exception):
        pass

    def run_jobs(*args, **kw):
        calls.append("fork")
        raise Forked

    monkeypatch.setattr(driver, "load_figure_fonts", lambda: calls.append("fonts"))
    monkeypatch.setattr(driver, "run_jobs", run_jobs)
    with pytest.raises(Forked):
        driver.run(driver.AnalyzeJob(str(tmp_path / "out"), progress=False))
    assert calls == ["fonts", "fork"]


def test_loading_the_figures_fonts_leaves_no_figure_open():
    import matplotlib.pyplot as plt
    before = plt.get_fignums()
    driver.load_figure_fonts()
    assert plt.get_fignums() == before
