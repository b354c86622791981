"""Paper Figs. 8b-9: the fold locus in (M_act, F_u) and its cusp, the critical unlock force.

    .venv/bin/python examples/fig9_cusp.py                  # writes out/examples/fig9_fold_loci.png

Two ways to the cusp: the paper's pipeline (a branch at F_u = 3.5 kN, its fold, the fold followed
in two parameters until the cusp) and a direct Newton solve of the cusp's defining system.
"""
import math
import os
import time

import mlg_pin
from mlg_pin.report.figures import fold_loci_figure
from mlg_pin.analysis.unlock import critical_unlock, fold_locus, locked_region_edges, unlock_case

gear = mlg_pin.Gear.load()
t = time.perf_counter()
case = unlock_case(gear, 3500.0)
locus = fold_locus(gear, case.branches["above"].points("LP")[0])
cp = locus.points("CP")[0]
print(f"pipeline: cusp at F_u = {cp.p['F_u']:.2f} N, theta_ov = {math.degrees(cp.observables['theta_ov']):.2f} deg "
      f"({time.perf_counter() - t:.2f} s)")
t = time.perf_counter()
cusp = critical_unlock(gear)
print(f"direct:   critical unlock force {cusp.critical_unlock_force:.2f} N at {math.degrees(cusp.critical_unlock_angle):.2f} deg "
      f"({time.perf_counter() - t:.2f} s); dF_uc/dk = {cusp.sensitivity['k']:.4f} N per N/m, "
      f"dF_uc/ds_l = {cusp.sensitivity['s_l'] / 1e3:.3f} N/mm")
edges = locked_region_edges(gear)
print(f"locked region: F_u between {edges['below']:.1f} and {edges['above']:.1f} N")
os.makedirs("out/examples", exist_ok=True)
fold_loci_figure({"above": locus}, {"above": cusp}, edges, "out/examples/fig9_fold_loci.png")
print("wrote out/examples/fig9_fold_loci.png")
