"""``mlg analyze``: run the analyses on the exact and the paper model and write the outputs.

The driver: DIR is checked and locked before any work, the gear loaded once (and checked, ``mlg
check``'s checks), then each model's analysis runs as its steps (``analysis.study``: the lock, the
cycle, the six cases, the loci and cusps, the Table 2 springs, the hold-force curves, the deflection
study) in forked worker processes, one per core at a time (``run_jobs``: they inherit the parent's
models, the figures' fonts loaded once before the first fork and the results of the steps they need,
and die with the run).  Each step renders its own
figures (``report.figures``) into the staging folder where it ran, so the figures spread over the
cores with the solves; once a model's steps are done its summary (``report.analyze``) and branch
files (``report.branches``) are written, and for the exact model the viewer page
(``viewer.branch_page``).  The parent writes report.md (``report.markdown``) and summary.json and
commits the staging folder into DIR as one unit (``mlg_pin.files``: a journal, ``summary.json``
moved last), so an interrupted run leaves the old outputs or the new ones.
"""
from __future__ import annotations

import json
import os
import time
import traceback
from dataclasses import dataclass

from .. import paper
from ..analysis import locks, study
from ..analysis.study import STEPS, Analysis
from ..errors import GearError, InputError, one_line
from ..files import OutputDir, Staging, write_json, write_text
from ..model import Gear, PaperModel
from ..report import figures
from ..report.actuator import checked_forces
from ..report.analyze import locked_states_json, summary
from ..report.branches import save_branches
from ..report.markdown import locked_states_markdown, report_markdown
from ..report.schema import PAPER_MODEL_SKIPPED, gear_identity, si_unit
from .actuator import answers_for
from .check import preflight
from .executor import RemoteTraceback, run_jobs

#: what ``mlg analyze`` writes in DIR as a folder / as files of a fixed name (checked before the work)
ANALYZE_DIRS = ("branches",)
ANALYZE_FILES = ("summary.json", "report.md", "viewer.html")

#: the status codes of a ``ModelRun``
DONE, SKIPPED = 0, 1


@dataclass
class ModelRun:
    """What one model's worker hands back: ``status`` (``DONE``, or ``SKIPPED`` with the one-line
    reason in ``message``: the paper's formulation failed on this gear) and, when done, the model's
    summary (summary.json's layout; its files are in the staging folder)."""
    name: str
    status: int
    message: str = ""
    summary: dict | None = None

    @property
    def done(self) -> bool:
        return self.status == DONE


@dataclass
class StepRun:
    """What one step's worker hands back: the step's result (``analysis.study``), its wall time (s)
    and the figures it rendered into the staging folder ({figure name: file name})."""
    result: object
    seconds: float
    figures: dict


@dataclass
class StepFailed:
    """A step that raised ``error`` (``trace``: its traceback): the steps that need it are not run,
    and the model's summary acts on the first failed step in the order of ``analysis.study.analyze``
    (as that function would have stopped there): the paper model's GearError (its analysis fails on
    this gear) skips it with the reason, any other error is raised."""
    error: BaseException
    trace: str

    def outcome(self, name: str) -> "ModelRun":
        """The paper model's SKIPPED run for a GearError; else the error is raised here."""
        if name != "exact" and isinstance(self.error, GearError):
            return ModelRun(name, SKIPPED, one_line(self.error))
        raise self.error from RemoteTraceback(self.trace)


#: the order the steps are started in when the two cores are free (the exact model's first, the
#: longest first, so that its viewer page overlaps the paper model's steps; measured in
#: benchmarks/analyze_phases.py)
START_ORDER = ("lock", "cases", "geometry", "table2", "loci", "cycle", "hold")


def _step_figures(step: str, st: Staging, prefix: str, label: str, model, result, *needs) -> dict:
    """The figures of one step's result into ``st``: {figure name: file name}."""
    figs = {}

    def go(name, fn, *args, **kw):
        path = st.path(f"{prefix}{name}.png")
        fn(*args, path, label, **kw)
        figs[name] = os.path.basename(path)

    if step == "cycle":
        go("cycle", figures.cycle_figure, result)
    elif step == "cases":
        go("cases", figures.cases_figure, result, theta_s=needs[0].structural_angle)
    elif step == "loci":
        go("fold_loci", figures.fold_loci_figure, result.loci, dict(result.cusps), result.edges)
        go("regions", figures.region_map_figure, result.boundaries, needs[1])
    elif step == "table2":
        go("table2", figures.table2_figure, result[1])
    elif step == "hold":
        go("hold_force", figures.hold_force_figure, result)
    elif step == "geometry" and result is not None:
        go("geometry", figures.geometry_figure, result, {n: si_unit(model, n) for n in result})
    return figs


def _step_job(name: str, model, staging: str, step: str, *needs, tick=None):
    """One step of ``model``'s analysis (built in the parent, inherited by this forked worker) on
    the results it needs (``StepRun``s), and its figures rendered into ``staging``.  The paper
    model's GearError (its analysis fails on this gear) is a ``StepFailed``, not an error: the
    exact model's run goes on (an error would end it, ``run_jobs``)."""
    failed = next((n for n in needs if isinstance(n, StepFailed)), None)
    if failed is not None:
        return failed
    (tick or (lambda s: None))(STEPS[list(study.STEP_NEEDS).index(step)])
    results = [n.result for n in needs]
    t0 = time.perf_counter()
    try:
        result = study.run_step(model, step, *results)
    except Exception as exc:                 # noqa: BLE001 - the summary acts on it, in the steps' order
        return StepFailed(exc, traceback.format_exc())
    seconds = time.perf_counter() - t0
    prefix, label = ("", "exact model") if name == "exact" else ("paper_model_", "paper model")
    return StepRun(result, seconds, _step_figures(step, Staging.attach(staging), prefix, label, model, result,
                                                  *results))


def _assemble(name: str, model, steps: dict) -> Analysis:
    """The model's ``Analysis`` of its steps' ``StepRun``s."""
    return study.assemble(model, name, {k: v.result for k, v in steps.items()},
                          {k: steps[k].seconds for k in study.STEP_NEEDS})


def _summary_job(name: str, model, staging: str, actuators: tuple, *steps, tick=None) -> ModelRun:
    """One model's summary (summary.json's layout) and branch files from its steps; a failed step
    (``StepFailed.outcome``) leaves none of the model's figures in the staging folder."""
    st = Staging.attach(staging)
    failed = next((s for s in steps if isinstance(s, StepFailed)), None)
    if failed is not None:
        for s in steps:
            for f in getattr(s, "figures", {}).values():
                os.remove(st.path(f))
        (tick or (lambda s: None))("done")
        return failed.outcome(name)
    steps = dict(zip(study.STEP_NEEDS, steps))
    a = _assemble(name, model, steps)
    s = summary(a, model)
    if actuators and name == "exact":
        # ``--actuator``: each force's unlock case traced on this model (an added key: the rest of
        # the summary is the same with or without it)
        s["actuators"] = answers_for(model, a, actuators)
    prefix = "" if name == "exact" else "paper_model_"
    s["branches"] = save_branches(st, a, prefix, model)
    s["figures"] = {f: file for k in study.STEP_NEEDS for f, file in steps[k].figures.items()}
    (tick or (lambda s: None))("done")
    return ModelRun(name, DONE, summary=s)


def _viewer_job(model, staging: str, *steps, tick=None) -> str:
    """The exact model's viewer page into ``staging``; its file name (None after a failed step:
    the summary raises its error)."""
    if any(isinstance(s, StepFailed) for s in steps):
        return None
    from ..viewer.branch_page import write_analysis_viewer     # plotly and meshcat: only when asked
    write_analysis_viewer(Staging.attach(staging).path("viewer.html"), model,
                          _assemble("exact", model, dict(zip(study.STEP_NEEDS, steps))))
    return "viewer.html"


def analysis_jobs(models: dict, staging: str, viewer: bool, actuators: tuple = ()) -> dict:
    """``run_jobs``'s jobs of ``mlg analyze``: per model (``name: model``) its steps (each renders
    its figures), then its summary; the exact model's viewer page once its steps are done.  Job
    names are ``"MODEL STEP"``; the summaries are ``"MODEL"``."""
    jobs = {}
    for name, model in models.items():
        for step in START_ORDER:
            needs = tuple(f"{name} {n}" for n in study.STEP_NEEDS[step])
            jobs[f"{name} {step}"] = (_step_job, (name, model, staging, step), needs)
        every = tuple(f"{name} {k}" for k in study.STEP_NEEDS)
        if viewer and name == "exact":
            jobs["exact viewer"] = (_viewer_job, (model, staging), every)
    for name, model in models.items():
        jobs[name] = (_summary_job, (name, model, staging, actuators), tuple(f"{name} {k}" for k in study.STEP_NEEDS))
    return jobs


def load_figure_fonts() -> None:
    """One small figure with a mathtext label drawn into memory here, in the parent: the fonts,
    mathtext's parser and the PNG writer that every figure loads on its first draw are loaded once,
    and the step workers forked after it inherit them (each loaded its own: about 0.1 s of CPU per
    step, measured in benchmarks/analyze_phases.py; this costs about 0.2 s)."""
    import io

    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(2.0, 1.5))
    ax.plot([0.0, 1.0], [0.0, 1.0], "--", label=r"$\theta_{ov}$")
    ax.set_xlabel("$M_{act}$ (kN·m)")
    ax.legend(fontsize=8)
    fig.savefig(io.BytesIO(), format="png", dpi=figures.DPI, bbox_inches="tight")
    plt.close(fig)


def _previous_files(out: str) -> list[str]:
    """The files an earlier ``mlg analyze`` (one that kept no record of them) wrote in ``out``,
    from its summary.json: they are replaced or deleted by the commit, not left as a mix."""
    try:
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
    except (OSError, ValueError):
        return []
    files = ["summary.json", "report.md"]
    for part in (s, s.get("paper_model") or {}):
        if not isinstance(part, dict):
            continue
        files += [f for f in (part.get("figures") or {}).values() if isinstance(f, str)]
        files += [f"{b}{ext}" for b in part.get("branches") or [] if isinstance(b, str) for ext in (".json", ".npz")]
        if isinstance(part.get("viewer"), str):
            files.append(part["viewer"])
    return files


def _models(gear: Gear, with_paper_model: bool, urdf, xacro_args) -> tuple[dict, str | None]:
    """{name: model} to analyse, and why the paper model is not among them (None if it is or was
    not asked for).  ``mlg check``'s checks first (a fraction of a second): a broken edit is its one
    line now, not a failure minutes into a worker.  The paper model is built from the gear's own
    description (the file is read once)."""
    paper_skipped = preflight(gear, gear.parameter_vector(), urdf, xacro_args)
    models = {"exact": gear}
    if with_paper_model and paper_skipped is None:
        try:
            models["paper"] = PaperModel(gear.description)
        except GearError as exc:
            paper_skipped = one_line(exc)
    return models, paper_skipped


@dataclass(frozen=True)
class AnalyzeJob:
    """What ``mlg analyze`` is asked to do, as the command line gave it (values in SI: the
    actuator forces in N)."""
    out: str
    urdf: str | None = None
    xacro_args: dict | None = None
    with_paper_model: bool = True
    viewer: bool = True
    actuators: tuple = ()                  # checked (``report.actuator.checked_forces``) before any work
    progress: bool = True


def run_analyze(out: str, urdf: str | None = None, progress: bool = True, with_paper_model: bool = True,
                viewer: bool = True, xacro_args: dict[str, str] | None = None, actuators=()) -> dict:
    """The README's main job (``run`` of an ``AnalyzeJob`` with these fields)."""
    return run(AnalyzeJob(out, urdf, xacro_args, with_paper_model, viewer, actuators, progress))


def lock_link_states(gear) -> list[str]:
    """The names of the gear's locked states of the lock links, in file order."""
    return [n for n, st in gear.description.locked_states.items() if st.kind == "lock_links"]


#: why a gear with several locked states of its lock links is not given the paper's analysis
PAPER_ANALYSIS_SKIPPED = ("the paper's analysis (the cycle, the six unlock cases, Table 2, the hold-force curves) "
                          "walks theta_ov as a global coordinate of the mechanism; with a lock at each end of the "
                          "stroke each theta_ov has one assembly per end, so each locked state is analysed from "
                          "its own end instead")


def _locked_states_run(gear: Gear, od: OutputDir, t0: float) -> dict:
    """``mlg analyze`` of a gear with several locked states of its lock links: each one's answers
    (``analysis.locks.answers``) into summary.json's ``locked_states`` and report.md, committed
    into the output folder as one unit."""
    st = od.staging
    s = _locked_states_summary(gear)
    s["wall_time_s"] = time.perf_counter() - t0
    write_text(st.path("report.md"), locked_states_markdown(s))
    write_json(st.path("summary.json"), s)
    od.commit("analyze", previous=_previous_files(od.out))
    return s


def _locked_states_summary(gear: Gear) -> dict:
    """summary.json of a gear with several locked states of its lock links (no wall time)."""
    answers = [locks.answers(gear, None, n) for n in lock_link_states(gear)]
    s = dict(model="exact", gear=gear_identity(gear), locked_state=gear.description.default_locked_state.name,
             locked_states=locked_states_json(gear, answers), paper_model=None)
    s[PAPER_MODEL_SKIPPED] = PAPER_ANALYSIS_SKIPPED
    return s


def run(job: AnalyzeJob) -> dict:
    """``mlg analyze``: the analyses of ``job`` into ``job.out``.  Returns the summary written to
    ``out/summary.json``.

    ``out`` is checked first (``OutputDir``: a bad location is one line before any work), then
    locked for the run, and the gear loaded and checked (``mlg check``'s checks: the first failure
    is a ``CheckFailed`` line, nothing written).  A paper model that cannot be built or analysed is
    skipped: ``paper_model`` null, ``paper_model_skipped`` the reason.  The exact and the paper
    model's steps run in worker processes, one per core at a time (``analysis_jobs``, ``run_jobs``:
    they die with this process and end at once on an interrupt); each writes into the same staging folder,
    committed into ``out`` at the end as one unit (``mlg_pin.files``).  ``actuators``: unlock
    actuator forces (N) whose effect opens the report (``app.actuator``; the summary's
    ``actuators``)."""
    t0 = time.perf_counter()
    actuators = checked_forces(job.actuators)      # before any work, the output folder included
    urdf, xacro_args, with_paper_model, viewer = job.urdf, job.xacro_args, job.with_paper_model, job.viewer
    od = OutputDir(job.out, dirs=ANALYZE_DIRS, files=ANALYZE_FILES)
    bar = None
    with od:                            # locked: a second writer is refused here, before any work
        gear = Gear.load(urdf, xacro_args=xacro_args)    # a bad URDF fails here, in one line, before any work
        if len(lock_link_states(gear)) > 1:
            if actuators:
                raise InputError(f"--actuator: the unlock cases it plays are the paper's analysis, which a gear with "
                                 f"several locked states of its lock links ({', '.join(lock_link_states(gear))}) "
                                 f"does not get: leave it out (the report gives each lock's unlock forces)")
            preflight(gear, gear.parameter_vector(), urdf, xacro_args)
            return _locked_states_run(gear, od, t0)
        models, paper_skipped = _models(gear, with_paper_model, urdf, xacro_args)
        st = od.staging
        load_figure_fonts()
        try:
            if job.progress:
                from tqdm import tqdm
                bar = tqdm(total=(len(STEPS) + 1) * len(models), desc="mlg analyze", unit="step", leave=True)

            def on_tick(job, step):
                if bar is not None:
                    bar.set_postfix_str(f"{job.split()[0]} model: {step}")
                    bar.update(1)
            runs = run_jobs(analysis_jobs(models, st.tmp, viewer, actuators), on_tick,
                            close_fds=[od.lock_fd] if od.lock_fd >= 0 else [], workers=os.cpu_count() or 1)
        finally:
            if bar is not None:
                bar.close()
        s = runs["exact"].summary
        if viewer:
            s["viewer"] = runs["exact viewer"]
        paper_run = runs.get("paper")
        if paper_run is not None and not paper_run.done:     # its build passed the check, its analysis failed
            paper_skipped = paper_run.message
        sp = paper_run.summary if paper_run is not None else None
        s["paper"] = paper.summary_block()
        if sp is not None:
            s["paper_model"] = sp
        elif with_paper_model:                     # asked for, not run: null, and why
            s["paper_model"], s[PAPER_MODEL_SKIPPED] = None, paper_skipped
        extra = ""
        if viewer:
            extra = ("Equilibrium branches linked to the 3-D gear, and the animated retraction/extension cycle: "
                     "open `viewer.html` in a browser (works offline).")
        s["wall_time_s"] = time.perf_counter() - t0
        write_text(st.path("report.md"), report_markdown(s, sp, s["figures"], None if sp is None else sp["figures"],
                                                         extra))
        write_json(st.path("summary.json"), s)
        od.commit("analyze", previous=_previous_files(od.out))
    return s
