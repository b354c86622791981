"""Paper Table 3 / Fig. 14: the lock spring (k, l_u, s_l) that minimizes the critical unlock force
while keeping the default design's lock angle theta_ov0 (a few seconds on 2 cores).

    .venv/bin/python examples/table3_optimization.py

The full study (multi-start, brute-force scan, GA baseline, trade-off curve, figures) is
``mlg optimize --out DIR``, i.e. ``mlg_pin.app.optimize.run_optimize``.
"""
import math

import mlg_pin
from mlg_pin.design import DesignEvaluator, kkt, optimize
from mlg_pin.report.optimize import PAPER_TABLE3

gear = mlg_pin.Gear.load()
ev = DesignEvaluator(gear)                    # F_uc(k, l_u, s_l) and theta_ov0 with exact gradients
default = ev.evaluate(ev.default_design)
res = optimize(ev, n_starts=1)                # SLSQP from the default design, constraint +/- 0.1 deg
best = res.best


def row(name, k, l_u, s_l, th, F):
    print(f"{name:<14} {k / 1e3:7.3f} {l_u:7.3f} {s_l:7.4f} {th:10.2f} {F / 1e3:8.3f}")


print(f"{'':<14} {'k kN/m':>7} {'l_u m':>7} {'s_l m':>7} {'theta_ov0':>10} {'F_uc kN':>8}")
for name, e in (("default", default), ("optimum", best)):
    row(name, *e.design, math.degrees(e.initial_overcentre_angle), e.critical_unlock_force)
for name in ("default", "optimum"):
    t = PAPER_TABLE3[name]
    row(f"paper {name}", t["k_N_per_m"], t["free_length_m"], t["s_l_m"], t["initial_overcentre_angle_deg"],
        t["critical_unlock_force_N"])
print(f"reduction {100 * (best.critical_unlock_force / default.critical_unlock_force - 1):+.1f} % "
      f"(paper {PAPER_TABLE3['reduction_percent']:+.0f} %) with {res.counts.model_evaluations} model evaluations")
k = kkt(ev, best)
print(f"active bounds: lower {k['active_lower']}, upper {k['active_upper']}; "
      f"d F_uc*/d theta_ov0 = {k['multiplier'] * math.pi / 180:.1f} N/deg")
print(f"+/-1 mm on s_l at the optimum: +/-{abs(best.grad_force[2]) * 1e-3:.1f} N of unlock force")
