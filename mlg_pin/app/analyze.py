"""``mlg analyze``: run the analyses on the exact and the paper model and write the outputs.

The driver: DIR is checked and locked before any work, the gear loaded once (and checked, ``mlg
check``'s checks), then the exact and the paper model are analysed in two forked worker
processes (``run_jobs``: they inherit the parent's models and die with the run), each rendering
its typed ``analysis.study.Analysis`` into the staging folder: summary (``report.analyze``),
branch files (``report.branches``), figures (``report.figures``) and, for the exact model, the
viewer page (``viewer.branch_page``).  The parent writes report.md (``report.markdown``) and
summary.json and commits the staging folder into DIR as one unit (``mlg_pin.files``: a journal,
``summary.json`` moved last), so an interrupted run leaves the old outputs or the new ones.
"""
from __future__ import annotations

import functools
import json
import os
import time
from dataclasses import dataclass

from .. import paper
from ..analysis.study import STEPS, Analysis, analyze
from ..errors import GearError, one_line
from ..files import OutputDir, Staging, write_json, write_text
from ..model import Gear, PaperModel
from ..report import figures
from ..report.actuator import checked_forces
from ..report.analyze import summary
from ..report.branches import save_branches
from ..report.markdown import report_markdown
from ..report.schema import PAPER_MODEL_SKIPPED, si_unit
from .actuator import answers_for
from .check import preflight
from .executor import run_jobs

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


def write_figures(st: Staging, a: Analysis, prefix: str, label: str, model=None) -> dict:
    """The figures of one model's analysis into ``st``: {figure name: file name}."""
    figs = {}

    def go(name, fn, *args, **kw):
        path = st.path(f"{prefix}{name}.png")
        fn(*args, path, label, **kw)
        figs[name] = os.path.basename(path)

    go("cycle", figures.cycle_figure, a.cycle)
    go("cases", figures.cases_figure, a.cases, theta_s=a.structural_angle)
    go("fold_loci", figures.fold_loci_figure, a.loci, dict(a.cusps), a.edges)
    go("regions", figures.region_map_figure, a.boundaries, a.cases)
    go("table2", figures.table2_figure, a.table2_curves)
    go("hold_force", figures.hold_force_figure, a.hold_curves)
    if a.geometry is not None and model is not None:
        go("geometry", figures.geometry_figure, a.geometry, {n: si_unit(model, n) for n in a.geometry})
    return figs


def _model_job(name: str, model, staging: str, viewer: bool, actuators: tuple = (), tick=None) -> ModelRun:
    """Analyse ``model`` (built in the parent, inherited by this forked worker) and render it into
    ``staging``; ``tick(step)`` reports progress to the parent.  The paper model's GearError (its
    analysis fails on this gear) is a SKIPPED run with the reason, not an error: the exact model's
    run goes on (an error would end it, ``run_jobs``)."""
    tick = tick or (lambda step: None)
    exact = name == "exact"
    try:
        a = analyze(model, name, progress=tick)
    except GearError as exc:
        if exact:
            raise
        tick("done")
        return ModelRun(name, SKIPPED, one_line(exc))
    st = Staging.attach(staging)
    prefix, label = ("", "exact model") if exact else ("paper_model_", "paper model")
    s = summary(a, model)
    if actuators and exact:
        # ``--actuator``: each force's unlock case traced on this model (an added key: the rest of
        # the summary is the same with or without it)
        s["actuators"] = answers_for(model, a, actuators)
    s["branches"] = save_branches(st, a, prefix, model)
    s["figures"] = write_figures(st, a, prefix, label, model)
    if viewer and exact:
        from ..viewer.branch_page import write_analysis_viewer     # plotly and meshcat: only when asked
        write_analysis_viewer(st.path("viewer.html"), model, a)
        s["viewer"] = "viewer.html"
    tick("done")
    return ModelRun(name, DONE, summary=s)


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


def run(job: AnalyzeJob) -> dict:
    """``mlg analyze``: the analyses of ``job`` into ``job.out``.  Returns the summary written to
    ``out/summary.json``.

    ``out`` is checked first (``OutputDir``: a bad location is one line before any work), then
    locked for the run, and the gear loaded and checked (``mlg check``'s checks: the first failure
    is a ``CheckFailed`` line, nothing written).  A paper model that cannot be built or analysed is
    skipped: ``paper_model`` null, ``paper_model_skipped`` the reason.  The exact and the paper
    model are analysed in two worker processes (this machine has two cores; ``run_jobs``: they die
    with this process and end at once on an interrupt); each writes into the same staging folder,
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
        models, paper_skipped = _models(gear, with_paper_model, urdf, xacro_args)
        st = od.staging
        try:
            if job.progress:
                from tqdm import tqdm
                bar = tqdm(total=(len(STEPS) + 1) * len(models), desc="mlg analyze", unit="step", leave=True)

            def on_tick(name, step):
                if bar is not None:
                    bar.set_postfix_str(f"{name} model: {step}")
                    bar.update(1)
            job = functools.partial(_model_job, actuators=actuators)
            runs = run_jobs({n: (job, (n, m, st.tmp, viewer)) for n, m in models.items()}, on_tick,
                            close_fds=[od.lock_fd] if od.lock_fd >= 0 else [])
        finally:
            if bar is not None:
                bar.close()
        s = runs["exact"].summary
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
