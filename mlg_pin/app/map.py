"""The driver of ``mlg map``: a typed job in, map.json and map.png out.

``run(job)`` checks before any work (each mistake one line): two axes, the cluster's options, the
output folder, the gear (loaded once), the axes against it, the grid's size.  It then owns the
output folder, the executor and Ctrl-C as ``app.tolerance`` does, runs ``studies.gridmap.run_map``,
adds the optimizer's answer if the folder holds one, and hands the results to ``report.studies``.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from typing import Callable

from ..errors import InputError
from ..files import OutputDir
from ..report.studies import print_map, write_map
from ..studies.gridmap import check_map, optimum_in, parse_axis, plan, run_map
from .interrupt import running_study
from .tolerance import ClusterOptions, StudyProgress

MAP_FILES = ("map.json", "map.png")
STATE_DIR = ".mlg-map"               # the chunks of the map in progress (kept for resuming)


@dataclass(frozen=True)
class MapJob:
    """One ``mlg map`` run: ``axes`` the two ``NAME=LOW:HIGH:POINTS`` texts (read in the gear's
    declared units once it is loaded); ``load_gear()`` returns (gear, p) (the command line's
    --urdf, --arg, --set), called once, after the output folder is checked."""
    axes: tuple
    out: str
    load_gear: Callable
    cluster: ClusterOptions = field(default_factory=ClusterOptions)
    progress: bool = True

    def check(self) -> None:
        if len(self.axes) != 2:
            raise InputError(f"--param must be given twice (two axes), got {len(self.axes)}")


def run(job: MapJob) -> int:
    """The map (the module docstring); prints its summary.  Returns the exit code (0)."""
    job.check()
    executor, workers, note = job.cluster.executor()
    od = OutputDir(job.out, files=MAP_FILES)
    gear, p = job.load_gear()
    axes = [parse_axis(t, gear) for t in job.axes]
    gears = check_map(axes, job.cluster.large)                 # the grid's size: before any work
    state = os.path.join(od.out, STATE_DIR)
    chunk = max(axes[1][1].size, 20)
    shown = StudyProgress("map", job.progress, gears, -(-gears // chunk),
                          resuming=f"mlg map: resuming the map in {state} (its chunks on disk are reused)")
    with running_study(od, "map"):
        if job.progress:
            print(plan(axes, workers) + note, file=sys.stderr, flush=True)
        try:
            out = run_map(gear, axes, p, state, executor, chunk=chunk, large=job.cluster.large,
                          on_start=shown.on_start, progress=shown.progress)
        finally:
            shown.close()
        out["gear"] = gear.provenance(p)
        opt = optimum_in(od.out, out["parameters"], gear, p)
        if opt is not None:
            out["optimum_SI"] = opt
        write_map(od.staging, out)
    print_map(out, job.out)
    return 0
