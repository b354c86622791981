"""Cost of one evaluation of the gear's equilibrium equations, beside the bare Pinocchio floor.

    .venv/bin/python benchmarks/model_residual.py

The floor is the Pinocchio calls the evaluation makes, timed alone on the same state: forward
kinematics + joint Jacobians, generalized gravity, and one point Jacobian per closure and
force-element end (residual); plus gravity derivatives, kinematic Hessians and one point Hessian
per end (Jacobian).  Medians of 15 runs of 200 calls.  Writes benchmarks/results.json
("model_residual") and the "model-residual" section of docs/benchmarks.md.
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


def main():
    gear = Gear.load()
    p = gear.parameter_vector(F_u=3500.0)
    x, p = gear.static_state(math.radians(30.0), p)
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

    t = dict(
        residual_s=median_time(lambda: gear.residual(x, p)),
        residual_jacobian_s=median_time(lambda: gear.residual_and_jacobian(x, p)),
        floor_residual_s=median_time(floor_residual),
        floor_residual_jacobian_s=median_time(floor_jacobian),
    )
    t["ratio_residual"] = t["residual_s"] / t["floor_residual_s"]
    t["ratio_residual_jacobian"] = t["residual_jacobian_s"] / t["floor_residual_jacobian_s"]
    info = machine_info()
    update_json(os.path.join(ROOT, "benchmarks", "results.json"), "model_residual", t)
    us = lambda s: f"{s * 1e6:.1f}"  # noqa: E731
    md = f"""## Gear equilibrium equations: one evaluation (`benchmarks/model_residual.py`)

{machine_line(info)}
State: theta_ov = 30 deg, F_u = 3.5 kN (nx = {gear.nx}). Medians of 15 x 200 calls.

| evaluation | mlg-pin (us) | bare Pinocchio floor (us) | ratio |
|---|---|---|---|
| residual F(x; p) | {us(t['residual_s'])} | {us(t['floor_residual_s'])} | {t['ratio_residual']:.1f} |
| residual + analytic Jacobian dF/d(x, p) | {us(t['residual_jacobian_s'])} | {us(t['floor_residual_jacobian_s'])} | {t['ratio_residual_jacobian']:.1f} |
"""
    update_doc_section("model-residual", md)
    print(md)


if __name__ == "__main__":
    main()
