"""A slow ramp of the retraction moment snaps the lock links where continuation puts the fold.

    .venv/bin/python examples/time_domain_crosscheck.py [--plot out.png]

F_u = 3.5 kN (the incompletely unlocked case of the paper's Fig. 7c): the fold of the above
branch is located by continuation, then the gear is simulated (mlg_pin.analysis.dynamics: 1-DOF dynamics
on the constraint manifold) while M_act rises at three rates from 90 % of the fold moment.  The
snap starts closer to the fold as the ramp slows.  Runs in about 5-15 s (each ramp stops at its
snap); with --plot the ramps go on to 1.3x the fold moment, about a minute.
"""
import argparse
import math

from mlg_pin import Gear
from mlg_pin.analysis.branches import structural_angle
from mlg_pin.analysis.dynamics import moment_ramp
from mlg_pin.analysis.folds import fold_search

DEG = math.pi / 180.0

ap = argparse.ArgumentParser()
ap.add_argument("--plot", help="save theta_ov(M_act) of the ramps beside the branch to this PNG")
args = ap.parse_args()

gear = Gear.load()
theta_s = structural_angle(gear)
F_u = 3500.0
folds = fold_search(gear, gear.parameter_vector(F_u=F_u), theta_s + 0.5 * DEG, 150 * DEG)
fold = next(f for f in folds if f.kind == "max")
print(f"F_u = {F_u / 1e3:.1f} kN: continuation fold FP_u^1 at M_act = {fold.retraction_moment:.1f} N*m, "
      f"theta_ov = {math.degrees(fold.theta_ov):.2f} deg")
print(f"{'ramp (N*m/s)':>13} {'snap at M_act (N*m)':>20} {'error':>8} {'theta_ov (deg)':>15} {'rhs evals':>10}")
runs = []
for rate in (30.0, 10.0, 3.0):
    r = moment_ramp(gear, F_u, 0.9 * fold.retraction_moment, 1.3 * fold.retraction_moment, rate,
                    (theta_s + 0.5 * DEG, fold.theta_ov), stop_after_snap=not args.plot)
    runs.append(r)
    s = r.simulation.snaps[0]
    print(f"{rate:13g} {r.snap_moment:20.1f} {r.snap_moment / fold.retraction_moment - 1:+8.2%} "
          f"{math.degrees(s.theta_start):15.2f} {r.simulation.n_rhs:10d}")

if args.plot:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mlg_pin.analysis.branches import trace_moment_branch

    br = trace_moment_branch(gear, gear.parameter_vector(F_u=F_u), 45 * DEG, theta_s, 65 * DEG)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(br.param_values("M_act") / 1e3, br.observables["theta_ov"] / DEG, "k-", lw=1, label="equilibria (continuation)")
    for r in runs:
        ax.plot(r.simulation.params["M_act"] / 1e3, r.simulation.theta / DEG, lw=0.8, label=f"ramp {abs(r.rate):g} N*m/s")
    ax.axvline(fold.retraction_moment / 1e3, ls=":", c="grey")
    ax.set(xlim=(0.85 * fold.retraction_moment / 1e3, 1.3 * fold.retraction_moment / 1e3), ylim=(20, 140),
           xlabel="M_act (kN*m)", ylabel="theta_ov (deg)", title=f"F_u = {F_u / 1e3:.1f} kN: snap at the fold")
    ax.legend(fontsize=8)
    fig.savefig(args.plot, dpi=120, bbox_inches="tight")
    print(f"wrote {args.plot}")
