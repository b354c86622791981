"""Paper Fig. 4-6: the retraction and extension cycle of the bundled gear.

    .venv/bin/python examples/fig5_retraction_cycle.py      # writes out/examples/fig5_cycle.png

Unlock (F_u 0 -> 6 kN), retract (M_act up), release (F_u -> 0), extend (M_act down): the lock
links snap at the fold FP_u onto the stops.  One sign convention throughout (theta_ov > 0 above
over-centre): FP_u (above) and D2 (below) are the two ends of that one snap at the same M_act,
the fold it starts from and where it would land without the stops (paper Fig. 5).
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
fu, d2 = cycle.fold_up, cycle.positions.get("D2")
print(f"extension snaps at FP_u: M_act = {fu.retraction_moment / 1e3:.3f} kN*m, theta_ov = "
      f"{math.degrees(fu.theta_ov):.2f} deg (above over-centre) -> stops at {math.degrees(cycle.stop.theta_ov):.1f} deg "
      f"(stop reaction {cycle.stop.stop_reaction:.1f} N*m)")
if d2 is not None:
    print(f"without the stops the same snap would land at D2: theta_ov = {math.degrees(d2.theta_ov):.2f} deg (below "
          f"over-centre), same M_act = {d2.retraction_moment / 1e3:.3f} kN*m: D2 is the snap's end, FP_u its start")
os.makedirs("out/examples", exist_ok=True)
cycle_figure(cycle, "out/examples/fig5_cycle.png")
print("wrote out/examples/fig5_cycle.png")
