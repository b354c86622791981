"""Paper Table 2 / Fig. 10: critical unlock force and angle for three springs.

    .venv/bin/python examples/table2_spring_cases.py
"""
import math

import mlg_pin
from mlg_pin.analysis.spring_study import table2_cases

gear = mlg_pin.Gear.load()
print(" k kN/m   l_u m   s_l m   F_uc kN   angle deg")
for (k, l_u, s_l), cusp in table2_cases(gear):
    print(f"{k / 1e3:6.1f} {l_u:7.3f} {s_l:7.3f} {cusp.critical_unlock_force / 1e3:9.3f} "
          f"{math.degrees(cusp.critical_unlock_angle):10.2f}")
