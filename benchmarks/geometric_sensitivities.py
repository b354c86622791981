"""The geometric parameters' derivatives on the bundled gear: dF/dp's columns and the cusp's sensitivities.

    .venv/bin/python benchmarks/geometric_sensitivities.py             # this checkout; refreshes the doc section
    PYTHONPATH=/path/to/other/checkout .venv/bin/python benchmarks/geometric_sensitivities.py \\
        --label before --save /tmp/before.json --no-doc                # the same figures for another checkout
    .venv/bin/python benchmarks/geometric_sensitivities.py --baseline /tmp/before.json   # with the before column

For every geometric parameter of the bundled gear, against independent references (Richardson
extrapolation of central differences at steps h, h/2, h/4 between gears rebuilt at p +- h, ``gear.at``):

- its column of dF/dp (``gear.differentiating([...]).jacobian``) at a state with the strut half
  retracted (every link's weight then works) and the forces off equilibrium (x's internal forces
  scaled by 1.3: every term of F counts): max |error| / max |column|;
- the cusp's sensitivities dF_uc/dp and d theta_ov,c/dp (``critical_unlock``) against the same
  extrapolation of cusp solves (tol 1e-11, each seeded by the design's own cusp): relative
  error; the spring's stiffness k as a control (analytic everywhere): theta_ov,c of a cusp
  solve scatters by ~1e-11 rad (the cusp's angle is ill-conditioned, F_uc is an extremum in it),
  so the angle's reference scatters by ~1e-6 relative (more for the masses' small
  sensitivities: ~1e-10 rad/kg absolute);
- two calls bit-identical: the Jacobian twice at the same (x, p), and the cusp's sensitivities
  of two solves from scratch and of one in a fresh process;
- the cost: ``residual_and_jacobian`` median with every geometric column against without
  (interleaved in one run, new states: 24 along the above branch, cycled).

Only the README's API is used, so the script runs on older checkouts (where the columns are
central differences of the residual between rebuilt gears).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import before_after_arguments, before_sentence, machine_info, machine_line, publish, save_and_baseline  # noqa: E402

from mlg_pin import Gear  # noqa: E402
from mlg_pin.unlock import critical_unlock  # noqa: E402

#: the references' step by unit (SI): a deflection or a length, an angle, a mass (relative)
STEP = {"m": 1e-4, "rad": 1e-4}
MASS_STEP = 1e-2
#: a control: the spring's stiffness, whose column of dF/dp is analytic on every checkout; the
#: reference's own scatter for the cusp's angle (ill-conditioned: F_uc is an extremum in theta_ov,
#: theta_ov,c is not) shows in its row
CONTROL = "k"


def step(gear, name, p) -> float:
    unit = gear.description.parameters[name].si_unit
    return STEP.get(unit, MASS_STEP * abs(float(p[gear.param_index(name)])))


def richardson(f, h):
    """f'(0) from central differences at h, h/2, h/4, extrapolated twice (error O(h^6))."""
    d = [(f(s) - f(-s)) / (2 * s) for s in (h, h / 2, h / 4)]
    d1 = [(4 * d[1] - d[0]) / 3, (4 * d[2] - d[1]) / 3]
    return (16 * d1[1] - d1[0]) / 15


def column_errors(gear):
    p = gear.parameter_vector(F_u=2000.0)
    x, p = gear.static_state(-2.5, p)          # theta_ov = -143 deg: the strut retracted by 40 deg
    x = x.copy()
    x[gear.nq:] *= 1.3
    names = gear.geometric_parameters
    _, Jp = gear.differentiating(names).jacobian(x, p)
    _, Jp2 = gear.differentiating(names).jacobian(x, p)
    out = {}
    for n in names:
        k = gear.param_index(n)

        def residual(s, k=k):
            q = p.copy()
            q[k] += s
            return gear.at(q).residual(x, q)

        ref = richardson(residual, step(gear, n, p))
        out[n] = float(np.abs(Jp[:, k] - ref).max() / np.abs(ref).max())
    return out, bool(np.array_equal(Jp, Jp2)), float(math.degrees(gear.retraction_angle(x)))


#: the cusp's geometric sensitivities of a fresh process (the issue saw them change run to run)
FRESH = ("import json, sys; sys.path.insert(0, %r); from mlg_pin import Gear; "
         "from mlg_pin.unlock import critical_unlock; g = Gear.load(); "
         "c = critical_unlock(g.differentiating(g.geometric_parameters), g.defaults.copy(), tol=1e-11); "
         "print(json.dumps([c.sensitivity, c.angle_sensitivity]))")


def fresh_process_sensitivities():
    import mlg_pin
    code = FRESH % os.path.dirname(os.path.dirname(os.path.abspath(mlg_pin.__file__)))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def cusp_errors(gear):
    names = gear.geometric_parameters
    model = gear.differentiating(names)
    p = gear.defaults.copy()
    cu = critical_unlock(model, p, tol=1e-11)
    again = critical_unlock(gear.differentiating(list(reversed(names))), p, tol=1e-11)
    fresh = fresh_process_sensitivities()
    same = all(cu.sensitivity[n] == again.sensitivity[n] == fresh[0][n]
               and cu.angle_sensitivity[n] == again.angle_sensitivity[n] == fresh[1][n] for n in names)
    out = {}
    for n in names + (CONTROL,):
        k = gear.param_index(n)
        memo = {}

        def solve(s, k=k):
            if s not in memo:
                q = p.copy()
                q[k] += s
                g = cu.p.copy()                      # the guess: the design's cusp, moved
                g[k] += s
                c = critical_unlock(gear, q, guess=(cu.x, g), tol=1e-11, sensitivities=False)
                memo[s] = (c.critical_unlock_force, c.critical_unlock_angle)
            return memo[s]

        h = step(gear, n, p)
        dF = richardson(lambda s: solve(s)[0], h)
        dth = richardson(lambda s: solve(s)[1], h)
        out[n] = dict(dF_uc=float(cu.sensitivity[n]), dF_uc_reference=float(dF),
                      F_uc_error=float(abs(cu.sensitivity[n] - dF) / abs(dF)),
                      dtheta=float(cu.angle_sensitivity[n]), dtheta_reference=float(dth),
                      theta_error=float(abs(cu.angle_sensitivity[n] - dth) / max(abs(dth), 1e-300)))
    return out, bool(same)


def cost(gear):
    every = gear.differentiating(gear.geometric_parameters)
    p = gear.parameter_vector(F_u=2000.0)
    states = [gear.static_state(th, p) for th in np.radians(np.linspace(5.0, 60.0, 24))]
    for x, q in states:                        # (the older checkouts build their neighbour gears here)
        every.residual_and_jacobian(x, q)
    plain, full = [], []
    for _ in range(15):                        # interleaved: the same load on both
        for fn, out in ((gear.residual_and_jacobian, plain), (every.residual_and_jacobian, full)):
            t = time.perf_counter()
            for _ in range(8):
                for x, q in states:
                    fn(x, q)
            out.append((time.perf_counter() - t) / (8 * len(states)))
    a, b = statistics.median(plain), statistics.median(full)
    return dict(residual_jacobian_us=a * 1e6, with_geometric_columns_us=b * 1e6, ratio=b / a,
                columns=len(gear.geometric_parameters))


def measure() -> dict:
    gear = Gear.load()
    cols, cols_same, theta1 = column_errors(gear)
    cusp, cusp_same = cusp_errors(gear)
    return dict(columns=cols, columns_bit_identical=cols_same, columns_theta1_deg=theta1, cusp=cusp,
                cusp_bit_identical=cusp_same, cost=cost(gear))


def table(now: dict, before: dict | None) -> str:
    cols = [("before", before), ("now", now)] if before else [("now", now)]
    head = "| parameter | " + " | ".join(f"dF/dp column, {c} | dF_uc/dp, {c} | d theta_ov,c/dp, {c}" for c, _ in cols) + " |"
    lines = [head, "|---|" + "---:|" * (3 * len(cols))]
    for n in now["columns"]:
        row = f"| {n} | "
        for _, d in cols:
            cu = d["cusp"].get(n, {})
            row += (f"{d['columns'][n]:.1e} | {cu.get('F_uc_error', math.nan):.1e} | "
                    f"{cu.get('theta_error', math.nan):.1e} | ")
        lines.append(row.rstrip())
    row = f"| {CONTROL} (control: analytic everywhere) | "
    for _, d in cols:
        cu = d["cusp"].get(CONTROL, {})
        row += f"analytic | {cu.get('F_uc_error', math.nan):.1e} | {cu.get('theta_error', math.nan):.1e} | "
    lines.append(row.rstrip())
    geo = [n for n in now["columns"]]
    worst = lambda d: (max(d["columns"].values()), max(d["cusp"][n]["F_uc_error"] for n in geo),  # noqa: E731
                       max(d["cusp"][n]["theta_error"] for n in geo))
    row = "| **max** (target) | "
    for _, d in cols:
        w = worst(d)
        row += f"**{w[0]:.1e}** (<= 1e-8) | **{w[1]:.1e}** (<= 1e-7) | **{w[2]:.1e}** (reference: ~1e-6 scatter) | "
    lines.append(row.rstrip())
    lines += ["", "| | " + " | ".join(c for c, _ in cols) + " |", "|---|" + "---:|" * len(cols)]
    for key, label in (("columns_bit_identical", "dF/dp twice at the same (x, p): bit-identical"),
                       ("cusp_bit_identical", "the cusp's sensitivities: two solves and one in a fresh process bit-identical")):
        lines.append(f"| {label} | " + " | ".join("yes" if d[key] else "no" for _, d in cols) + " |")
    for key, label in (("residual_jacobian_us", "residual + Jacobian, no geometric column (us)"),
                       ("with_geometric_columns_us", "residual + Jacobian with every geometric column (us)"),
                       ("ratio", "  ratio")):
        lines.append(f"| {label} | " + " | ".join(f"{d['cost'][key]:.1f}" for _, d in cols) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    before_after_arguments(ap)
    a = ap.parse_args(argv)
    now = measure()
    now["label"], now["machine"] = a.label, machine_info()
    before = save_and_baseline(a, now, "geometric_sensitivities")
    md = ["## Geometric sensitivities (`benchmarks/geometric_sensitivities.py`)", "", machine_line(now["machine"]), "",
          f"Bundled gear. Errors are relative, against Richardson extrapolation (h, h/2, h/4) of differences between "
          f"rebuilt gears: dF/dp at theta_ov = -143 deg (theta1 = {now['columns_theta1_deg']:.1f} deg) with the "
          f"internal forces off equilibrium; the cusp's sensitivities against differences of cusp solves (tol 1e-11). "
          f"Cost: medians of interleaved runs (measured under load)." + before_sentence(before), "", table(now, before)]
    publish(a, "geometric_sensitivities", "geometric-sensitivities", "\n".join(md), now, before)


if __name__ == "__main__":
    main()
