"""The branch files of ``mlg analyze``: every branch an ``analysis.study.Analysis`` traced, as
continuation's JSON + NPZ pair (``continuation.Branch.load``) under ``branches/``, with the
model's provenance (file, sha256, xacro args) in its metadata and every number's unit."""
from __future__ import annotations

import os

from ..analysis.study import Analysis
from ..files import Staging
from ..units import branch_units
from .text import KN

#: the file stem of the retraction cycle's branch above over-centre; the unlock force it was
#: traced at is in the branch's own parameters, not in its name
CYCLE_RETRACTION = "cycle_retraction"


def save_branches(st: Staging, a: Analysis, prefix: str, model=None) -> list[str]:
    """Write every traced branch of ``a`` into ``st``'s ``branches/`` (names prefixed ``prefix``);
    returns their paths relative to the output folder, without extension."""
    names = []
    origin = {} if model is None else {**model.provenance(), "made_by": "mlg analyze"}

    def save(br, name):
        if br is None:
            return
        br.metadata = {**br.metadata, **origin}
        if model is not None:                    # units: every number of the file labelled (as mlg trace's)
            br.units = branch_units(model, br)
        br.save(st.path(os.path.join("branches", f"{prefix}{name}")))
        names.append(f"branches/{prefix}{name}")

    save(a.cycle.above_branch, CYCLE_RETRACTION)
    save(a.cycle.below_branch, "cycle_below_Fu0")
    save(a.cycle.extension_branch, "cycle_above_Fu0_extension")
    for c in a.cases:
        for piece, br in c.branches.items():
            save(br, f"case_{c.unlock_force * KN:g}kN_{piece}")
    for side, br in a.loci.items():
        save(br, f"fold_locus_{side}")
    for h in a.hold_curves:
        save(h.branch, f"hold_force_vs_{h.parameter}")
    return names
