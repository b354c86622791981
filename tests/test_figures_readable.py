"""Issue 19, finding 7: the report's PNG figures read at a glance.

Checked on the drawn matplotlib figures (the figure functions return them open with path None):
the M_act axis spans the data that matters (not +-60 kN*m, nor 30 kN*m for a cycle that ends at
23), the fold labels and other texts do not overlap (their renderer boxes), the cycle's three
branches have distinct colours and solid legend lines, the legend keys solid/dashed, the paper's
fold names sit on the right folds, every branch is drawn from its deployed end, and no jargon."""
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402

from mlg_pin import paper  # noqa: E402
from mlg_pin.analysis.cycle import retraction_cycle  # noqa: E402
from mlg_pin.analysis.unlock import unlock_case  # noqa: E402
from mlg_pin.report import figures as F  # noqa: E402
from mlg_pin.report.optimize import paper_optimum_note  # noqa: E402

JARGON = ("EP", "limit point", "saddle-node", "not allowed", "trace's limit")


@pytest.fixture(scope="module")
def cycle(gear):
    return retraction_cycle(gear)


@pytest.fixture(scope="module")
def cases(gear):
    return [unlock_case(gear, f) for f in paper.CASE_FORCES]


BOUNDARIES = dict(above_cusp=4318.1, above_edge=3005.6, below_edge=1599.1, below_cusp=733.7)


@pytest.fixture(scope="module")
def figs(cycle, cases):
    """The three figures, drawn once (the tests only read them)."""
    out = dict(cycle=F.cycle_figure(cycle, None), cases=F.cases_figure(cases, None),
               regions=F.region_map_figure(BOUNDARIES, cases, None))
    yield out
    for f in out.values():
        plt.close(f)


def _texts(fig):
    """Every visible text of a figure with its box: axes texts, annotations, legend texts."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    out = []
    for ax in fig.axes:
        out += [(ax, t, t.get_window_extent(r)) for t in ax.texts if t.get_visible() and t.get_text().strip()]
    return out


def _overlapping(fig):
    items = _texts(fig)
    return [(a[1].get_text(), b[1].get_text()) for i, a in enumerate(items) for b in items[i + 1:]
            if a[0] is b[0] and a[2].overlaps(b[2])]


def _legend_texts(fig):
    legs = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    return [t.get_text() for lg in legs for t in lg.get_texts()]


def _all_words(fig):
    return [t.get_text() for _, t, _ in _texts(fig)] + _legend_texts(fig) + [ax.get_title() for ax in fig.axes]


def test_the_moment_axis_spans_the_data_that_matters(cycle, cases, figs):
    fig = figs["cycle"]
    lo, hi = fig.axes[0].get_xlim()
    ms = [p.retraction_moment / 1e3 for p in cycle.positions.values()] + [cycle.fold_up.retraction_moment / 1e3]
    assert lo <= min(ms) and hi >= max(ms)                 # every position and FP_u on the axis
    assert lo > -0.1 * max(ms) and hi < 1.2 * max(ms)      # and not much more (was -5..30, the issue's -60..60)
    fig = figs["cases"]
    folds = [f.retraction_moment / 1e3 for c in cases for f in c.folds]
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        assert lo <= 0.0 <= hi and lo <= min(folds) and hi >= max(folds)
        assert lo > -3 and hi < 30                         # the retracted ends are at ~23 kN*m


def test_no_two_texts_overlap(figs):
    for fig in figs.values():
        assert _overlapping(fig) == []


def test_the_cycle_branches_have_distinct_colours_and_solid_legend_lines(figs):
    fig = figs["cycle"]
    ax = fig.axes[0]
    drawn = {to_rgb(ln.get_color()) for ln in ax.get_lines() if len(ln.get_xdata()) > 50}
    grey = {c for c in drawn if max(c) - min(c) < 0.05}
    assert len(drawn - grey) >= 3                          # above (F_u on), extension, below: three colours
    leg = ax.get_legend()
    entries = {t.get_text(): h for t, h in zip(leg.get_texts(), leg.legend_handles)}
    branch_entries = [h for t, h in entries.items() if "over-centre" in t]
    assert len(branch_entries) == 3
    assert len({to_rgb(h.get_color()) for h in branch_entries}) == 3
    assert all(h.get_linestyle() == "-" for h in branch_entries)   # the extension was drawn dashed
    styles = {h.get_linestyle(): t for t, h in entries.items() if "equilibria" in t}
    assert "stable" in styles["-"] and "unstable" in styles["--"]


def test_the_fold_labels_name_the_paper_folds(cases, figs):
    """3.5 kN (Fig. 7c): FP_u^1 is the fold a rising moment snaps at (the larger M_act of the two
    above over-centre), FP_u^2 the other; the labels sit at those folds."""
    i = paper.CASE_FORCES.index(3500.0)
    case = cases[i]
    above = sorted((f for f in case.folds if f.piece == "above"), key=lambda f: f.retraction_moment)
    assert len(above) == 2
    ax = figs["cases"].axes[i]
    labels = {t.get_text(): t.xy for t in ax.texts if t.get_text().startswith("FP")}
    assert labels["FP$_u^1$"][0] == pytest.approx(above[1].retraction_moment / 1e3, rel=1e-6)
    assert labels["FP$_u^2$"][0] == pytest.approx(above[0].retraction_moment / 1e3, rel=1e-6)


def test_every_branch_is_drawn_from_its_deployed_end(cycle, cases):
    brs = [cycle.above_branch, cycle.below_branch, cycle.extension_branch]
    brs += [br for c in cases for br in c.branches.values()]
    flipped = 0
    for br in brs:
        t1 = br.observables["theta1"]
        *_, t1d, _ = F.oriented_dense(br, br.param_values(str(br.param)))
        assert t1d[0] <= t1d[-1]
        flipped += t1[0] > t1[-1]
    assert flipped > 0          # some branches are traced from the retracted end: the drawing turns them


def test_the_region_map_shows_the_zero_case_whole(figs):
    fig = figs["regions"]
    ax = fig.axes[0]
    lo, _ = ax.get_xlim()
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    axbox = ax.get_window_extent(r)
    zero = next(t for t in ax.texts if t.get_text() == "0")
    assert lo < 0 and zero.get_window_extent(r).x0 >= axbox.x0      # the "0" is not cut at the edge


def test_each_region_name_fits_its_band(cases):
    """The paper model's below-incomplete band is 0.73 kN wide: its name was cut by the lines."""
    narrow = dict(above_cusp=4309.0, above_edge=3138.0, below_edge=1463.0, below_cusp=730.0)
    for bounds in (BOUNDARIES, narrow):
        fig = F.region_map_figure(bounds, cases, None)
        ax = fig.axes[0]
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        lo_x = ax.get_xlim()[0]
        edges = [lo_x] + [bounds[k] / 1e3 for k in ("below_cusp", "below_edge", "above_edge", "above_cusp")]
        edges.append(ax.get_xlim()[1])
        names = [t for t in ax.texts if "\n" in t.get_text()]
        assert len(names) == 5
        for t, lo, hi in zip(sorted(names, key=lambda t: t.get_position()[0]), edges[:-1], edges[1:]):
            bb = t.get_window_extent(r)
            x0, x1 = ax.transData.transform((lo, 0))[0], ax.transData.transform((hi, 0))[0]
            assert x0 <= bb.x0 and bb.x1 <= x1, t.get_text()
        plt.close(fig)


def test_plain_words_no_jargon(figs):
    for fig in figs.values():
        words = " ".join(_all_words(fig))
        for j in JARGON:
            assert j not in words, j
    words = " ".join(_all_words(figs["cycle"]))
    assert "solid: stable" in words and "dashed: unstable" in words and "D2" in words


def test_the_optimization_figure_explains_the_paper_optimum():
    """The paper's optimum falls in the scan's white area; the caption says why, from the
    optimization's own numbers (k its (l_u, s_l) needs here vs the k bound)."""
    result = dict(target_initial_overcentre_angle_deg=-49.54, bounds=dict(k_N_per_m=[2000.0, 8000.0]),
                  paper_lu_sl_with_k_from_constraint=dict(k_N_per_m=9726.3, free_length_m=0.25, s_l_m=0.102),
                  paper_optimum_in_model=dict(k_N_per_m=4820.0, initial_overcentre_angle_deg=-32.06,
                                              critical_unlock_force_N=2053.6))
    note = paper_optimum_note(result)
    assert "k = 9.73 kN/m" in note and "above the 8 kN/m bound" in note and "-32.1 deg" in note
    result["paper_lu_sl_with_k_from_constraint"]["k_N_per_m"] = 5000.0
    assert "within the bounds" in paper_optimum_note(result)


@pytest.mark.parametrize("name", ["cycle", "cases", "regions"])
def test_the_file_is_the_figure_cut_as_matplotlibs_tight_cuts_it(cycle, cases, name, tmp_path):
    """The PNG written with the box measured once (``report.png.save_tight``) has the pixels of
    matplotlib's own ``bbox_inches="tight"`` (which lays the figure out once more first)."""
    import io
    draw = dict(cycle=lambda path: F.cycle_figure(cycle, path), cases=lambda path: F.cases_figure(cases, path),
                regions=lambda path: F.region_map_figure(BOUNDARIES, cases, path))[name]
    fig = draw(None)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    buf.seek(0)
    path = str(tmp_path / f"{name}.png")
    draw(path)
    ours, theirs = plt.imread(path), plt.imread(buf)
    assert ours.shape == theirs.shape
    assert np.array_equal(ours, theirs)
