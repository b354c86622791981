"""Paper Fig. 4-6: the retraction and extension cycle of the bundled gear.

    .venv/bin/python examples/fig5_retraction_cycle.py      # writes out/examples/fig5_cycle.png

Unlock (F_u 0 -> 6 kN), retract (M_act up), release (F_u -> 0), extend (M_act down): the lock
links snap at the fold FP_u onto the stops.
"""
import math
import os

import mlg_pin
from mlg_pin.analysis.cycle import retraction_cycle
from mlg_pin.report.figures import cycle_figure

gear = mlg_pin.Gear.load()
cycle = retraction_cycle(gear, unlock_force=6000.0)
for name, pos in cycle.positions.items():
    print(f"{pos.name:12s} theta1 {math.degrees(pos.theta1):8.3f} deg  theta_ov {math.degrees(pos.theta_ov):8.2f} deg"
          f"  M_act {pos.retraction_moment / 1e3:7.3f} kN*m  F_u {pos.unlock_force / 1e3:5.2f} kN")
fu = cycle.fold_up
print(f"extension snaps at FP_u: M_act = {fu.retraction_moment / 1e3:.3f} kN*m, theta_ov = "
      f"{math.degrees(fu.theta_ov):.2f} deg -> stops at {math.degrees(cycle.stop.theta_ov):.1f} deg "
      f"(stop reaction {cycle.stop.stop_reaction:.1f} N*m)")
os.makedirs("out/examples", exist_ok=True)
cycle_figure(cycle, "out/examples/fig5_cycle.png")
print("wrote out/examples/fig5_cycle.png")
