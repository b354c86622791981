"""Is my unlock actuator enough?  The answer ``mlg analyze --actuator`` opens its report with.

    .venv/bin/python examples/actuator_enough.py 4kN 5kN

For each force: the unlock case played at that force (F_u raised at M_act = 0, then M_act raised
until the gear is retracted), its region (paper Fig. 8), whether and where the retraction snaps,
and the margin to the critical unlock force F_uc (the cusp).
"""
import sys

import mlg_pin
from mlg_pin.analysis.unlock import critical_unlock, locked_region_edges
from mlg_pin.app.actuator import actuator_answer
from mlg_pin.report.actuator import parse_actuator_force

forces = [parse_actuator_force(a) for a in (sys.argv[1:] or ["4kN"])]
gear = mlg_pin.Gear.load()
F_uc = critical_unlock(gear).critical_unlock_force
edges = locked_region_edges(gear)
print(f"critical unlock force F_uc = {F_uc / 1e3:.3f} kN")
for F in forces:
    a = actuator_answer(gear, F, F_uc, (edges["below"], edges["above"]))
    print(f"F_u = {F / 1e3:g} kN: {a.verdict()}")
