"""Every number quoted from the paper, once: Yin, Neild, Jiang, Knowles, Lowenberg, "Optimization
of a Main Landing Gear Locking Mechanism Using Bifurcation Analysis", J. Aircraft 54(6), 2017.

SI inside (N, N/m, m, rad), as everywhere in mlg-pin; the JSON blocks that reports print keep the
paper's own units in their key names.  Spring parameters are given in the order of the lock
spring's roles (stiffness, free length, lower attachment distance), the paper's (k, l_u, s_l):
the analyses map them onto a model's parameters through its roles (``model.roles``), never by the
bundled gear's names.
"""
from __future__ import annotations

import math

from .units import DEG

#: Sec. V.C: theta_ov where the side-stay is straight (the edge of the completely locked band)
STRUCTURAL_ANGLE = 20.0 * DEG
#: Table 3, default design: the lock ability theta_ov0 (F_u = 0, M_act = 0, no stops)
INITIAL_OVERCENTRE_ANGLE = -45.0 * DEG
#: Sec. IV.C / Table 3: the critical unlock force (N) and the critical unlock angle
CRITICAL_UNLOCK_FORCE = 4227.0
CRITICAL_UNLOCK_ANGLE = 33.6 * DEG

#: Fig. 7: the six unlock forces (N) of the paper's cases, and the region the paper gives each
CASE_FORCES = (6000.0, 5000.0, 3500.0, 2500.0, 1500.0, 0.0)
CASE_REGIONS = {6000.0: "above_unlocked", 5000.0: "above_unlocked", 3500.0: "above_incomplete",
                2500.0: "locked", 1500.0: "below_incomplete", 0.0: "below_unlocked"}

#: Fig. 5 / Sec. III: the unlock force of the retraction cycle (N)
CYCLE_UNLOCK_FORCE = 6000.0
#: Fig. 8b: one case on each side whose first fold starts the fold-locus continuation (N)
FOLD_LOCUS_CASES = {"above": 3500.0, "below": 1500.0}

#: Table 2: three lock springs (stiffness N/m, free length m, s_l m) whose critical unlock force
#: rises while the critical unlock angle stays at 33.6 deg (the paper's claim)
TABLE2 = ((2000.0, 0.34, 0.05), (4000.0, 0.365, 0.10), (6000.0, 0.39, 0.15))
TABLE2_ANGLE_CLAIM = "unchanged (33.6 deg) for the three cases"

#: Sec. V.C: the design variables' bounds (stiffness N/m, free length m, s_l m); also Fig. 11's ranges
SPRING_BOUNDS = ((2000.0, 8000.0), (0.2, 0.5), (0.05, 0.4))

#: Fig. 11: the unlock force that holds theta_ov = 0 against each spring parameter
HOLD_FORCE_CLAIM = "linear in k (up) and l_u (down); in s_l rises, falls, rises (two limit points)"
HOLD_FORCE_SHAPE = {0: "linear, rising", 1: "linear, falling", 2: "rises, falls, rises: two limit points"}

#: Table 3: the default and the optimized spring (stiffness N/m, free length m, s_l m), their lock
#: ability (rad) and critical unlock force (N); the reduction is (optimum / default - 1), in percent
TABLE3_DEFAULT = dict(spring=(6000.0, 0.34, 0.225), initial_overcentre_angle=-45.0 * DEG,
                      critical_unlock_force=4227.0)
TABLE3_OPTIMUM = dict(spring=(4820.0, 0.25, 0.102), initial_overcentre_angle=-45.2 * DEG,
                      critical_unlock_force=2664.0)
#: (optimum / default - 1) * 100, the one sign convention of every "change" in mlg-pin
TABLE3_CHANGE_PERCENT = -37.0


def table3_row(design: dict) -> dict:
    """A Table 3 design in the JSON layout of the reports (units in the keys)."""
    k, l_u, s_l = design["spring"]
    return dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l,
                initial_overcentre_angle_deg=round(math.degrees(design["initial_overcentre_angle"]), 12),
                critical_unlock_force_N=design["critical_unlock_force"])


def summary_block() -> dict:
    """The paper's numbers in the JSON layout of ``summary.json["paper"]`` (units in the keys)."""
    opt = TABLE3_OPTIMUM
    return dict(structural_angle_deg=20.0, initial_overcentre_angle_deg=-45.0,
                critical_unlock_force_N=CRITICAL_UNLOCK_FORCE, critical_unlock_angle_deg=33.6,
                cases={str(int(k)): v for k, v in CASE_REGIONS.items()},
                table2_critical_unlock_angle=TABLE2_ANGLE_CLAIM, hold_force=HOLD_FORCE_CLAIM,
                optimum=dict(k_N_per_m=opt["spring"][0], free_length_m=opt["spring"][1], s_l_m=opt["spring"][2],
                             initial_overcentre_angle_deg=-45.2,
                             critical_unlock_force_N=opt["critical_unlock_force"],
                             reduction_percent=TABLE3_CHANGE_PERCENT))
