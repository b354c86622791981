"""`mlg view` of the paper model's branch files (`mlg analyze`'s DIR/branches/paper_model_*): the
paper's planar equations reach states the 3-D gear does not take (the bundled gear's 0 kN case
runs to theta_ov = 153 deg, past where the gear's loops close), and the page refused the whole
file ("the loops do not close at theta_ov = 152.865 deg").  It now draws the longest run of
points the 3-D gear takes and says so in the branch's label."""
import math

import numpy as np
import pytest

from continuation import Branch
from mlg_pin.viewer import branch_page


@pytest.fixture(scope="module")
def paper_branch_file(gear, tmp_path_factory):
    from mlg_pin.analysis.unlock import unlock_case
    from mlg_pin.model.paper_model import PaperModel
    paper = PaperModel(gear.description)
    br = unlock_case(paper, 0.0).branches["above"]
    br.metadata = {**br.metadata, **gear.provenance(), "made_by": "mlg analyze"}
    stem = str(tmp_path_factory.mktemp("paper") / "paper_model_case_0kN_above")
    br.save(stem)
    return stem, paper, Branch.load(stem)


def test_a_paper_model_branch_is_drawn_where_the_3d_gear_takes_its_states(gear, paper_branch_file):
    stem, paper, br = paper_branch_file
    theta = np.array([paper.at(np.asarray(p, float)).overcentre_angle(x) for x, p in zip(br.x, br.p)])
    _, views = branch_page.gear_for_branch_files([stem], gear=gear)
    (v,) = views
    n = len(v.branch)
    assert 2 <= n < len(br), (n, len(br))                  # some points dropped, most kept
    kept = [int(np.argmin(np.abs(theta - t))) for t in
            [paper.at(np.asarray(p, float)).overcentre_angle(x) for x, p in zip(v.branch.x, v.branch.p)]]
    assert kept == list(range(kept[0], kept[0] + n))       # one run of consecutive points
    assert f"paper model: points {kept[0] + 1}-{kept[-1] + 1} of {len(br)}" in v.label
    # every point drawn: the 3-D gear closed at the paper state's theta_ov (each loop's 3-D gap is
    # only the component a planar loop's equations leave out, as at every solution of the gear)
    for q, k in zip(v.configurations, kept):
        assert gear.overcentre_angle(q) == pytest.approx(theta[k], abs=1e-9)
        for _, gap, dropped in gear.closure_gaps(q):
            assert abs(gap - abs(dropped or 0.0)) < 1e-9
    # the dropped ones lie beyond the drawn run's over-centre angles (the branch's far end)
    dropped = sorted(set(range(len(br))) - set(kept))
    assert all(abs(theta[k]) > max(abs(theta[kept])) for k in dropped), np.degrees(theta[dropped])
    assert max(abs(theta[dropped])) > math.radians(150)
    page = branch_page.build_branch_page(gear, views, None, title="paper model branch")
    assert "paper model: points" in page
