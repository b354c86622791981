"""Paper Fig. 11: the unlock force holding the lock links straight (theta_ov = 0, M_act = 0)
against the spring stiffness, free length and attachment point.

    .venv/bin/python examples/fig11_hold_force.py           # writes out/examples/fig11_hold_force.png
"""
import os

import mlg_pin
from mlg_pin.report.figures import hold_force_figure
from mlg_pin.analysis.spring_study import hold_force_curve

gear = mlg_pin.Gear.load()
curves = [hold_force_curve(gear, name) for name in ("k", "l_u", "s_l")]
for c in curves:
    if c.linear_fit:
        print(f"{c.parameter}: linear, slope {c.linear_fit[0]:.5g} N per unit, R^2 = {c.linear_fit[2]:.6f}")
    print(f"{c.parameter}: limit points {c.limit_points}")
os.makedirs("out/examples", exist_ok=True)
hold_force_figure(curves, "out/examples/fig11_hold_force.png")
print("wrote out/examples/fig11_hold_force.png")
