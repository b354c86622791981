"""Write ``out/viewer_sweep.html``: a self-contained 3-D animation of the gear.

The lock links are swept quasi-statically from the lock-link stop (below over-centre) to
40 deg above over-centre; at each frame the retraction moment M_act that holds the gear in
equilibrium is solved for (shown as n/a where it is unbounded).  The page needs no server and
no network: open it in any browser.  The overlay shows theta1, theta_ov, M_act and F_u.

With ``--unlock`` it writes ``out/viewer_unlock.html`` instead: the unlock actuator force F_u
rises at a retraction moment of 20 kN*m until the fold FP_u, where the gear snaps (the frame
labelled "snap at FP_u").

    .venv/bin/python examples/view_gear.py [--unlock] [--out DIR] [--urdf PATH]
"""
import argparse
import math
import os
import sys
import time

import mlg_pin
from mlg_pin import viewer


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out", help="output directory (default: out)")
    ap.add_argument("--urdf", default=None, help="gear URDF (default: the bundled gear)")
    ap.add_argument("--unlock", action="store_true", help="the unlock sweep with its snap at FP_u")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    gear = mlg_pin.Gear.load(args.urdf)
    os.makedirs(args.out, exist_ok=True)
    if args.unlock:
        p = gear.parameter_vector(M_act=20e3)
        frames = viewer.unlock_sweep_frames(gear, p)
        path = os.path.join(args.out, "viewer_unlock.html")
        title = "Unlock at M_act = 20 kN*m: F_u rising to the fold FP_u"
    else:
        p = gear.parameter_vector()
        frames = viewer.theta_sweep_frames(gear, p, stop=math.radians(40.0), n=81)
        path = os.path.join(args.out, "viewer_sweep.html")
        title = "theta_ov sweep from the stop to 40 deg above over-centre"
    viewer.write_static_html(path, gear, frames, fps=20, title=title, p=p)
    print(f"wrote {path}: {len(frames)} frames, {os.path.getsize(path) / 1e6:.1f} MB, "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
