"""The driver of ``mlg tolerance``: a typed job in, tolerance.json and its figures out.

``run(job)`` checks everything it can before any work, in this order (each mistake one line):
the counts, the cluster's options (a scheduler answers at the address given), the output folder,
the gear (loaded once), the spec, the study's size.  It then owns the output folder (staged,
committed as one unit), the executor (a Dask cluster: ``app.executor``) and Ctrl-C
(``app.interrupt``: the study ends within 2 s), runs ``studies.tolerance.run_tolerance`` and hands
its results to ``report.studies``.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from typing import Callable

from ..errors import InputError
from ..files import OutputDir
from ..report.studies import print_tolerance, write_tolerance
from ..studies.engine import DEFAULT_CHUNK, MAX_GEARS, check_size
from ..studies.spec import load_spec
from ..studies.tolerance import gears_of, plan, run_tolerance
from .executor import DaskCluster, check_cluster
from .interrupt import running_study

TOLERANCE_FILES = ("tolerance.json", "tolerance_histograms.png", "tolerance_tornado.png")
STATE_DIR = ".mlg-tolerance"         # the chunks of the study in progress (kept for resuming)
#: the fewest Monte Carlo samples a study takes (fewer give no percentile intervals)
MIN_SAMPLES = 8


@dataclass(frozen=True)
class ClusterOptions:
    """Where a study runs: an existing Dask scheduler (``tcp://`` or ``tls://HOST:PORT``, with its
    TLS files) or, by default, an embedded LocalCluster of ``workers`` processes (default one per
    core); ``large`` confirms a study of more than ``engine.CONFIRM_GEARS`` gears."""
    scheduler: str | None = None
    tls_ca_file: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    workers: int | None = None
    large: bool = False

    def executor(self):
        """(the executor, not yet entered; the workers the time estimate counts on, and the words
        after it): the options checked before any work, a scheduler asked who it is."""
        address, security = check_cluster(self.scheduler, self.tls_ca_file, self.tls_cert, self.tls_key)
        if address is not None:
            return DaskCluster(address, None, security), 1, " (estimate for one worker)"
        return DaskCluster(None, self.workers, None), self.workers or os.cpu_count() or 1, ""


@dataclass(frozen=True)
class ToleranceJob:
    """One ``mlg tolerance`` run.  ``load_gear()`` returns (gear, p) (the command line's --urdf,
    --arg: it echoes and routes them); it is called once, after the output folder is checked."""
    spec: str
    out: str
    load_gear: Callable
    samples: int = 1024
    seed: int = 0
    cluster: ClusterOptions = field(default_factory=ClusterOptions)
    chunk: int | None = None
    progress: bool = True
    label: str = "the bundled gear"

    def check(self) -> None:
        if self.samples < MIN_SAMPLES:
            raise InputError(f"--samples {self.samples}: at least {MIN_SAMPLES}")
        if self.samples > MAX_GEARS:
            raise InputError(f"--samples {self.samples}: at most {MAX_GEARS:,} (docs/tolerance.md)")
        if self.chunk is not None and self.chunk < 1:
            raise InputError(f"--chunk {self.chunk}: at least 1")


class StudyProgress:
    """What a study prints on stderr once its executor runs: where (workers, dashboard, the state
    of its chunk folder), then a tqdm bar of its chunks; nothing if not ``enabled``."""

    def __init__(self, what: str, enabled: bool, gears: int, chunks: int, resuming: str = ""):
        self.what, self.enabled, self.gears, self.chunks, self.resuming = what, enabled, gears, chunks, resuming
        self.bar = None

    def on_start(self, info: dict, how: str) -> None:
        if not self.enabled:
            return
        if how == "resuming" and self.resuming:
            print(self.resuming, file=sys.stderr, flush=True)
        print(f"mlg {self.what}: {self.gears} gears on {info['workers']} Dask worker(s); dashboard "
              f"{info['dashboard'] or '(none)'}; chunks: {how}", file=sys.stderr)
        from tqdm import tqdm
        self.bar = tqdm(total=self.chunks, desc=f"mlg {self.what}", unit="chunk")

    def progress(self, done: int, total: int) -> None:
        if self.bar is not None:
            self.bar.n = done
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def run(job: ToleranceJob) -> int:
    """The study (the module docstring); prints its summary.  Returns the exit code (0)."""
    job.check()
    executor, workers, note = job.cluster.executor()
    od = OutputDir(job.out, files=TOLERANCE_FILES)           # checked before the work
    gear, _ = job.load_gear()
    spec = load_spec(job.spec, gear)                           # every spec mistake: one line, now
    gears = gears_of(spec, job.samples)
    check_size(gears, job.cluster.large, "tolerance study")
    chunk = job.chunk or DEFAULT_CHUNK
    shown = StudyProgress("tolerance", job.progress, gears, -(-gears // chunk))
    with running_study(od, "tolerance"):
        if job.progress:
            print(plan(spec, job.samples, workers) + note, file=sys.stderr, flush=True)
        try:
            out, values = run_tolerance(gear, spec, job.samples, job.seed, os.path.join(od.out, STATE_DIR),
                                        executor, chunk=chunk, label=job.label, large=job.cluster.large,
                                        on_start=shown.on_start, progress=shown.progress)
        finally:
            shown.close()
        out["gear"] = gear.provenance()
        write_tolerance(od.staging, out, values)
    print_tolerance(out, job.out)
    return 0
