"""Paper Fig. 7-8: the equilibria for six unlock forces and the region each falls in.

    .venv/bin/python examples/fig7_unlock_force_cases.py    # writes out/examples/fig7_cases.png
"""
import math
import os

import mlg_pin
from mlg_pin.report.figures import cases_figure
from mlg_pin import paper
from mlg_pin.analysis.unlock import unlock_case

gear = mlg_pin.Gear.load()
cases = [unlock_case(gear, F) for F in paper.CASE_FORCES]
for c in cases:
    folds = ", ".join(f"{f.retraction_moment / 1e3:.2f} kN*m at {math.degrees(f.theta_ov):.1f} deg ({f.piece})"
                      for f in c.folds)
    print(f"F_u = {c.unlock_force / 1e3:4.1f} kN: {c.region:17s} folds: {folds}")
os.makedirs("out/examples", exist_ok=True)
cases_figure(cases, "out/examples/fig7_cases.png")
print("wrote out/examples/fig7_cases.png")
