"""Cost of one evaluation of the gear's equilibrium equations, beside the bare Pinocchio floor.

    .venv/bin/python benchmarks/model_residual.py

The floor is what a per-point evaluation needs from Pinocchio, timed alone on the same state:
forward kinematics + joint Jacobians, generalized gravity, and one point Jacobian per closure and
force-element end (residual); plus gravity derivatives, kinematic Hessians and one point Hessian
per end (Jacobian).  mlg-pin's evaluation makes fewer calls than that (one pass and the gravity
terms, every point in batch from it); the "Pinocchio calls made" column times the calls it does
make, the rest of its time being numpy.  Also timed: closing the loops by Newton from a configuration
0.5 deg away (``Gear.assemble`` with a seed) and a whole static state from there
(``Gear.static_state``).  Medians of 15 runs of 200 calls (50 for the last two).  Writes
benchmarks/results.json ("model_residual") and the "model-residual" section of docs/benchmarks.md.
"""
import math
import os
import sys

import numpy as np
import pinocchio as pin

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import ROOT, machine_info, machine_line, median_time, update_doc_section, update_json  # noqa: E402

from mlg_pin import Gear  # noqa: E402

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
THETA_OV = math.radians(30.0)
# issue 10, part 6: the targets on this state, and the medians before it (same script and machine)
TARGET_S = dict(residual_s=30e-6, residual_jacobian_s=100e-6)
BEFORE_S = dict(residual_s=71.7e-6, residual_jacobian_s=261.9e-6, assemble_seeded_s=169.5e-6,
                static_state_seeded_s=605.8e-6)


def main():
    gear = Gear.load()
    p = gear.parameter_vector(F_u=3500.0)
    x, p = gear.static_state(THETA_OV, p)
    m, d = gear.model, gear.data
    q = x[: gear.nq].copy()
    # the points the evaluation uses: 2 per closure, 2 per element
    vals = dict(zip(gear.param_names, p))
    pts = [(cl.end1.joint, cl.end1.body) for cl in gear.closures] + \
          [(cl.end2.joint, cl.end2.body) for cl in gear.closures]
    for tp in gear._springs + gear._actuators:
        for att, spec in zip(tp.elem.ends, tp.ends):
            pts.append((spec.joint, spec.body * pin.SE3(np.eye(3), att.local_point(vals))))

    def floor_residual():
        pin.computeJointJacobians(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)
        for j, M in pts:
            pin.getFrameJacobian(m, d, j, M, LWA)

    def floor_jacobian():
        pin.computeJointJacobians(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)
        pin.computeGeneralizedGravityDerivatives(m, d, q)
        pin.computeJointKinematicHessians(m, d)
        for j, M in pts:
            pin.getFrameJacobian(m, d, j, M, LWA)
            pin.getFrameKinematicHessian(m, d, j, M, LWA)

    def calls_residual():
        pin.computeJointJacobians(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)

    def calls_jacobian():
        pin.computeJointJacobians(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)
        pin.computeGeneralizedGravityDerivatives(m, d, q)

    near = THETA_OV + math.radians(0.5)
    t = dict(
        residual_s=median_time(lambda: gear.residual(x, p)),
        residual_jacobian_s=median_time(lambda: gear.residual_and_jacobian(x, p)),
        floor_residual_s=median_time(floor_residual),
        floor_residual_jacobian_s=median_time(floor_jacobian),
        calls_residual_s=median_time(calls_residual),
        calls_residual_jacobian_s=median_time(calls_jacobian),
        assemble_seeded_s=median_time(lambda: gear.assemble(theta_ov=near, seed=q), number=50),
        static_state_seeded_s=median_time(lambda: gear.static_state(near, p, seed=q), number=50),
    )
    t["ratio_residual"] = t["residual_s"] / t["floor_residual_s"]
    t["ratio_residual_jacobian"] = t["residual_jacobian_s"] / t["floor_residual_jacobian_s"]
    info = machine_info()
    update_json(os.path.join(ROOT, "benchmarks", "results.json"), "model_residual", t)
    us = lambda s: f"{s * 1e6:.1f}"  # noqa: E731
    md = f"""## Gear equilibrium equations: one evaluation (`benchmarks/model_residual.py`)

{machine_line(info)}
State: theta_ov = 30 deg, F_u = 3.5 kN (nx = {gear.nx}). Medians of 15 x 200 calls.

| evaluation | mlg-pin (us) | bare Pinocchio floor (us) | ratio | Pinocchio calls made (us) | target (us) | before issue 10.6 (us) |
|---|---|---|---|---|---|---|
| residual F(x; p) | {us(t['residual_s'])} | {us(t['floor_residual_s'])} | {t['ratio_residual']:.1f} | {us(t['calls_residual_s'])} | {us(TARGET_S['residual_s'])} | {us(BEFORE_S['residual_s'])} |
| residual + analytic Jacobian dF/d(x, p) | {us(t['residual_jacobian_s'])} | {us(t['floor_residual_jacobian_s'])} | {t['ratio_residual_jacobian']:.1f} | {us(t['calls_residual_jacobian_s'])} | {us(TARGET_S['residual_jacobian_s'])} | {us(BEFORE_S['residual_jacobian_s'])} |

The floor is a per-point evaluation's Pinocchio calls (a point Jacobian, and for dF/dx a kinematic
Hessian, per closure and element end); mlg-pin's evaluation instead takes every point in batch
from one pass (`computeJointJacobians`, gravity, gravity derivatives: the "calls made" column),
with the second derivatives in closed form, so the rest of its time is numpy.

Closing the loops by Newton from a configuration 0.5 deg away (`Gear.assemble(theta_ov=..., seed=...)`):
{us(t['assemble_seeded_s'])} us (before: {us(BEFORE_S['assemble_seeded_s'])} us); the static state there
(`Gear.static_state`: assembly, force balance, check): {us(t['static_state_seeded_s'])} us (before:
{us(BEFORE_S['static_state_seeded_s'])} us); medians of 15 x 50 calls.
"""
    update_doc_section("model-residual", md)
    print(md)


if __name__ == "__main__":
    main()
