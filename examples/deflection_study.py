"""Beyond the paper (after Knowles et al. 2013): the down-lock against the gear's geometry.

    .venv/bin/python examples/deflection_study.py         # writes out/examples/deflection_study.png

The airframe point A deflected +-5 mm along each axis and the side-stay plane turned +-2 deg about
OA: at each geometry the critical unlock force, the lock ability theta_ov0 and the locked band are
re-solved on the gear at that geometry (``gear.at(p)``). Then the deflection's derivative of F_uc
from the cusp's sensitivity (``gear.differentiating``).
"""
import math
import os
import time

import mlg_pin
from mlg_pin.analysis.geometry_study import geometry_study
from mlg_pin.analysis.unlock import critical_unlock
from mlg_pin.report.figures import geometry_figure

gear = mlg_pin.Gear.load()
t = time.perf_counter()
study = geometry_study(gear)
print(f"deflection study: {sum(len(v) for v in study.values())} gears in {time.perf_counter() - t:.1f} s")
print(f"{'parameter':24s} {'value':>10s} {'F_uc kN':>8s} {'theta_ov0 deg':>14s} {'band kN':>16s}")
for name, pts in study.items():
    unit = gear.description.parameters[name].si_unit
    for pt in pts:
        v = f"{pt.value * 1e3:+.2f} mm" if unit == "m" else f"{math.degrees(pt.value):+.2f} deg"
        print(f"{name:24s} {v:>10s} {pt.critical_unlock_force / 1e3:8.4f} "
              f"{math.degrees(pt.initial_overcentre_angle):14.3f} "
              f"{pt.locked_band[0] / 1e3:7.4f}-{pt.locked_band[1] / 1e3:.4f}")
cusp = critical_unlock(gear.differentiating(["delta_A_y"]))
print(f"dF_uc/d(delta_A_y) = {cusp.sensitivity['delta_A_y'] / 1e3:.3f} N/mm (the cusp's sensitivity)")
os.makedirs("out/examples", exist_ok=True)
geometry_figure(study, {n: gear.description.parameters[n].si_unit for n in study},
                "out/examples/deflection_study.png", "exact model")
print("wrote out/examples/deflection_study.png")
