"""Paper Fig. 7-8: the equilibria for six unlock forces and the region each falls in.

    .venv/bin/python examples/fig7_unlock_force_cases.py    # writes out/examples/fig7_cases.png
"""
import math
import os

import mlg_pin
from mlg_pin.report.figures import cases_figure
from mlg_pin import paper
from mlg_pin.analysis.unlock import unlock_case
from mlg_pin.report.actuator import REGION_WORDS, fold_name

gear = mlg_pin.Gear.load()
cases = [unlock_case(gear, F) for F in paper.CASE_FORCES]
for c in cases:
    # the paper's fold names (FP_u^1: where a rising M_act snaps the links above over-centre)
    folds = ", ".join(f"{fold_name(f, c.folds)} {f.retraction_moment / 1e3:.2f} kN*m at {math.degrees(f.theta_ov):.1f} deg"
                      for f in c.folds)
    print(f"F_u = {c.unlock_force / 1e3:4.1f} kN: {REGION_WORDS[c.region]:41s} folds: {folds}")
os.makedirs("out/examples", exist_ok=True)
cases_figure(cases, "out/examples/fig7_cases.png")
print("wrote out/examples/fig7_cases.png")
