"""Studies (`mlg tolerance`, `mlg map`) refuse what they cannot do before any work, in one line,
and their outputs are honest after it (issue 23 findings 4, 5, 7, 10; issue 19 findings 7, 8).
Mostly the checks themselves (no cluster); a few command lines, and one small map."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from mlg_pin.app.executor import ClusterError, check_scheduler, scheduler_security
from mlg_pin.errors import GearError
from mlg_pin.report.studies import map_figure
from mlg_pin.studies import engine
from mlg_pin.studies.engine import EngineError, check_size
from mlg_pin.studies.gridmap import MAX_AXIS_POINTS, optimum_in, parse_axis
from mlg_pin.studies.spec import MAX_SPEC_BYTES, SpecError, load_spec

MLG = os.path.join(os.path.dirname(sys.executable), "mlg")


def write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def mlg(*argv, timeout=120):
    r = subprocess.run([MLG, *argv], capture_output=True, text=True, timeout=timeout)
    return r.returncode, r.stdout, [ln for ln in r.stderr.splitlines() if ln.strip()]


def in_process(capsys, *argv):
    """``mlg ARGV`` run here (a refusal before any work needs no process of its own)."""
    from mlg_pin.cli import main
    try:
        rc = main(list(argv))
    except SystemExit as exc:               # argparse's usage errors
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, [ln for ln in cap.err.splitlines() if ln.strip()]


def one_line(rc, lines, says):
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("mlg: error:") and says in lines[0], (rc, lines)
    assert "Traceback" not in lines[0]


# ----------------------------------------------------------------------------- scheduler addresses (finding 5)
@pytest.mark.parametrize("address, says", [
    ("", "give the address"),
    ("   ", "give the address"),
    ("ucx://127.0.0.1:8786", "scheme 'ucx://'"),
    ("inproc://x", "scheme 'inproc://'"),
    ("tcp://127.0.0.1:notaport", "HOST:PORT"),
    ("tcp://127.0.0.1", "HOST:PORT"),
    ("tcp://", "HOST:PORT"),
    ("tcp://127.0.0.1:0", "not in 1-65535"),
    ("tcp://127.0.0.1:65536", "not in 1-65535"),
    ("tcp://127.0.0.1:8786/path", "HOST:PORT"),
    ("tcp://a b:8786", "HOST:PORT"),
])
def test_a_malformed_or_unsupported_scheduler_address_is_one_line(address, says):
    with pytest.raises(ClusterError) as e:
        check_scheduler(address)
    assert says in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("address, norm", [
    ("tcp://127.0.0.1:8786", "tcp://127.0.0.1:8786"), ("TLS://host.example:1", "tls://host.example:1"),
    ("127.0.0.1:8786", "tcp://127.0.0.1:8786"), ("tcp://[::1]:8786", "tcp://[::1]:8786"),
])
def test_a_well_formed_address_is_taken(address, norm):
    assert check_scheduler(address) == norm


def test_tls_needs_its_three_files_or_a_dask_configuration(tmp_path):
    with pytest.raises(ClusterError, match="needs --tls-ca-file"):
        scheduler_security("tls://127.0.0.1:8786")                  # nothing given, nothing configured
    with pytest.raises(ClusterError, match="missing --tls-key"):
        scheduler_security("tls://127.0.0.1:8786", "ca.pem", "cert.pem")
    with pytest.raises(ClusterError, match="address is tcp://"):
        scheduler_security("tcp://127.0.0.1:8786", "ca.pem", "cert.pem", "key.pem")
    with pytest.raises(ClusterError, match="--tls-ca-file '/nonexistent/ca.pem'"):
        scheduler_security("tls://127.0.0.1:8786", "/nonexistent/ca.pem", "cert.pem", "key.pem")
    with pytest.raises(ClusterError, match="not a certificate or key file"):
        scheduler_security("tls://127.0.0.1:8786", "/dev/zero", "/dev/zero", "/dev/zero")
    files = [write(tmp_path, "x", n) for n in ("ca.pem", "cert.pem", "key.pem")]
    sec = scheduler_security("tls://127.0.0.1:8786", *files)
    assert (sec.tls_ca_file, sec.tls_client_cert, sec.tls_client_key) == tuple(files) and sec.require_encryption
    import dask                                                      # or Dask's configuration
    with dask.config.set({"distributed.comm.tls.ca-file": files[0]}):   # ... all of it
        with pytest.raises(ClusterError, match="needs --tls-ca-file"):
            scheduler_security("tls://127.0.0.1:8786")
    with dask.config.set({"distributed.comm.tls.ca-file": files[0], "distributed.comm.tls.client.cert": files[1],
                          "distributed.comm.tls.client.key": files[2]}):
        sec = scheduler_security("tls://127.0.0.1:8786")
        assert sec.tls_ca_file == files[0] and sec.tls_client_cert == files[1]


@pytest.mark.parametrize("address, says", [
    ("tls://127.0.0.1:1", "--tls-ca-file"), ("ucx://127.0.0.1:1", "scheme"),
    ("tcp://127.0.0.1:notaport", "HOST:PORT"), ("", "give the address"),
])
def test_scheduler_addresses_on_the_command_line_are_one_line(tmp_path, capsys, address, says):
    """Before: TypeError tracebacks (tls://, ucx://), "invalid literal for int()", and '' silently
    ran the embedded cluster."""
    spec = write(tmp_path, "[study]\nsobol_samples = 0\n[parameters]\nk = { normal = '1%' }\n")
    rc, out, err = in_process(capsys, "tolerance", "--spec", spec, "--samples", "8", "--quiet", "--out", str(tmp_path / "o"),
                       f"--scheduler={address}")
    one_line(rc, err, says)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


# ----------------------------------------------------------------------------- bounded memory (finding 4)
@pytest.fixture(scope="module")
def gear():
    from mlg_pin import Gear
    return Gear.load()


def test_a_spec_file_is_read_no_further_than_its_limit(gear, tmp_path):
    t0 = time.time()
    with pytest.raises(SpecError, match="larger than"):
        load_spec("/dev/zero", gear)                               # before: MemoryError
    big = write(tmp_path, "#" * (MAX_SPEC_BYTES + 1))
    with pytest.raises(SpecError, match="larger than"):
        load_spec(big, gear)
    assert time.time() - t0 < 5


@pytest.mark.parametrize("depth", [50, 100_000])
def test_a_deeply_nested_spec_is_one_line(gear, tmp_path, depth):
    """Before: RecursionError at 10^5."""
    text = "[parameters]\nk = { normal = " + "[" * depth + "]" * depth + " }\n"
    with pytest.raises(SpecError, match="nested"):
        load_spec(write(tmp_path, text), gear)


def test_sample_counts_and_study_sizes_are_checked_before_any_work(gear, tmp_path, capsys):
    with pytest.raises(SpecError, match="sobol_samples"):               # before: MemoryError
        load_spec(write(tmp_path, "[study]\nsobol_samples = 1000000000\n[parameters]\nk = { normal = '1%' }\n"),
                  gear)
    with pytest.raises(EngineError, match="limit"):
        check_size(engine.MAX_GEARS + 1, True, "tolerance study")
    with pytest.raises(EngineError, match="add --large"):
        check_size(engine.CONFIRM_GEARS + 1, False, "map")
    check_size(engine.CONFIRM_GEARS + 1, True, "map")                  # confirmed: it runs
    check_size(engine.CONFIRM_GEARS, False, "map")
    rc, out, err = in_process(capsys, "tolerance", "--spec", "examples/tolerance_spec.toml", "--samples", "1000000000",
                       "--out", str(tmp_path / "o"))
    one_line(rc, err, "at most 1,000,000")


def test_a_map_grid_is_checked_before_any_work(gear, tmp_path, capsys):
    """Before: --param k=2000:8000:1000000000000 ended in MemoryError; a 10^6-point map ran silently."""
    with pytest.raises(GearError, match=f"more than {MAX_AXIS_POINTS}"):
        parse_axis("k=2000:8000:1000000000000", gear)
    with pytest.raises(GearError, match="not a whole number"):
        parse_axis("k=2000:8000:1_000", gear)
    with pytest.raises(GearError, match="below the minimum 0 N/m"):          # finding 7: before, a map
        parse_axis("k=-8000:-2000:3", gear)                                   # written, then exit 2
    assert parse_axis("k=2kN/m:8kN/m:3", gear)[1].tolist() == [2000.0, 5000.0, 8000.0]
    rc, out, err = in_process(capsys, "map", "--param", "k=2000:8000:1000", "--param", "l_u=0.3:0.4:1000",
                       "--out", str(tmp_path / "o"))
    one_line(rc, err, "add --large")
    assert "1,000,000 gears" in err[0] and " h on " in err[0]           # the size and its time, in words
    assert not (tmp_path / "o" / "map.json").exists()


# ----------------------------------------------------------------------------- spec values (finding 7)
@pytest.mark.parametrize("law, says", [
    ("m1 = { normal = '200%' }", "not above the file's minimum 0 kg"),       # before: the whole study, then
    ("k = { normal = '1000N/m' }", "not above the file's minimum 0 N/m"),    # "Too many bins for data range"
    ("l4 = { uniform = ['-0.4m', '0.01m'] }", "its low bound"),
    ("delta_A_y = { tolerance = 1e308 }", "not finite"),                 # found by the fuzz: -inf drawn
    ("side_stay_plane_angle = { normal = '30deg' }", "beyond +-180 deg"),
])
def test_a_law_that_can_draw_below_the_declared_minimum_is_refused(gear, tmp_path, law, says):
    with pytest.raises(SpecError) as e:
        load_spec(write(tmp_path, f"[parameters]\n{law}\n"), gear)
    assert says in str(e.value) and "\n" not in str(e.value)


def test_the_lowest_sample_of_an_accepted_law_is_above_the_minimum(gear, tmp_path):
    """The rule's number is the sampler's: the lowest value the design can draw (a unit-cube
    coordinate at its clip) for the widest accepted normal law stays above the minimum."""
    from scipy.stats import norm
    from mlg_pin.studies.spec import U_CLIP, Z_LOWEST
    assert Z_LOWEST >= -norm.ppf(U_CLIP)
    sigma = 6000.0 / Z_LOWEST * 0.999
    spec = load_spec(write(tmp_path, f"[parameters]\nk = {{ normal = {sigma!r} }}\n"), gear)
    assert float(spec.tolerances[0].ppf(U_CLIP)) > 0.0
    with pytest.raises(SpecError):
        load_spec(write(tmp_path, f"[parameters]\nk = {{ normal = {6000.0 / Z_LOWEST * 1.001!r} }}\n"), gear)


# ----------------------------------------------------------------------------- figures on degenerate data
def _tol_out(values):
    from mlg_pin.studies.tolerance import describe
    stats = {k: describe(v) for k, v in values.items()}
    return dict(statistics=stats, first_order={}, sampler="sobol", seed=0,
                tornado={"k": {"low": {"critical_unlock_force": float("nan")},
                               "high": {"critical_unlock_force": float("nan")}}})


@pytest.mark.parametrize("case", ["constant", "below_resolution", "one", "none"])
def test_tolerance_figures_never_fail_on_degenerate_data(tmp_path, case):
    """Before: "Too many bins for data range" (a spread below the values' floating-point
    resolution) after the whole study."""
    from mlg_pin.report.studies import histograms
    y = {"constant": np.full(20, 4318.142), "below_resolution": 4318.142 + np.arange(20) * 1e-13,
         "one": np.array([4318.142]), "none": np.full(5, np.nan)}[case]
    values = {"critical_unlock_force": y, "initial_overcentre_angle": y * 0 - 0.86}
    path = tmp_path / "h.png"
    histograms(_tol_out(values), values, str(path))
    assert path.stat().st_size > 5000


@pytest.mark.parametrize("case", ["constant", "one_point", "with_nans"])
def test_map_figure_never_fails_on_degenerate_data(tmp_path, case):
    F = {"constant": np.full((3, 2), 4318.0), "one_point": np.array([[4318.0, np.nan], [np.nan, np.nan]]),
         "with_nans": np.array([[4000.0, np.nan, 4100.0], [np.nan, 4200.0, 4300.0]])}[case]
    T = np.where(np.isfinite(F), -0.86, np.nan)
    a, b = np.linspace(2000, 8000, F.shape[0]), np.linspace(0.3, 0.4, F.shape[1])
    out = dict(parameters=["k", "l_u"], units={"k": "N/m", "l_u": "m"}, values_SI={"k": a.tolist(), "l_u": b.tolist()},
               critical_unlock_force_N=F.tolist(), initial_overcentre_angle_rad=T.tolist(),
               file_values_SI={"k": 6000.0, "l_u": 0.34}, lock_ability_of_the_file_rad=-0.86)
    path = tmp_path / "m.png"
    map_figure(out, str(path))
    assert path.stat().st_size > 5000


def test_the_optimum_is_drawn_as_in_the_slice_only_if_its_other_variables_are_the_maps(gear, tmp_path):
    """Issue 19 finding 7: the optimizer's star was drawn filled on a slice at another s_l, its
    legend "s_l = 0.1066 SI", half off the corner."""
    (tmp_path / "optimization.json").write_text(json.dumps(dict(
        variables=["k", "l_u", "s_l"], variable_keys=["k_N_per_m", "l_u_m", "s_l_m"],
        optimum=dict(k_N_per_m=2000.0, l_u_m=0.5, s_l_m=0.1066))))
    p = gear.parameter_vector()
    opt = optimum_in(str(tmp_path), ["k", "l_u"], gear, p)
    assert opt["others_SI"] == {"s_l": 0.1066} and opt["slice_SI"] == {"s_l": pytest.approx(0.225)}
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    a, b = np.linspace(2000, 8000, 3), np.linspace(0.3, 0.5, 3)
    F = np.full((3, 3), 4300.0) + a[:, None] * 0.01 + b[None, :] * 100
    out = dict(parameters=["k", "l_u"], units={"k": "N/m", "l_u": "m"}, values_SI={"k": a.tolist(), "l_u": b.tolist()},
               critical_unlock_force_N=F.tolist(), initial_overcentre_angle_rad=(F * 0 - 0.86).tolist(),
               file_values_SI={"k": 6000.0, "l_u": 0.34})
    drawn = {}
    real_savefig = plt.Figure.savefig

    def spy(fig, *args, **kw):
        ax = fig.axes[0]
        leg = ax.get_legend()
        drawn["labels"] = [t.get_text() for t in leg.get_texts()]
        star = [ln for ln in ax.get_lines() if ln.get_marker() == "*"][0]
        drawn["face"] = star.get_markerfacecolor()
        drawn["xlim"], drawn["ylim"] = ax.get_xlim(), ax.get_ylim()
        return real_savefig(fig, *args, **kw)
    plt.Figure.savefig = spy
    try:
        map_figure(out, str(tmp_path / "map.png"), opt)
        label = [t for t in drawn["labels"] if "optimizer" in t][0]
        assert "s_l = 106.6 mm" in label and "225 mm" in label and "SI" not in label
        assert drawn["face"] == "none"                                  # hollow: another slice
        x0, x1 = drawn["xlim"]                                         # the corner star inside the frame
        assert x0 < 2.0 < x1 and drawn["ylim"][0] < 500.0 < drawn["ylim"][1] and drawn["ylim"][1] > 500.0 + 1.0
        opt["slice_SI"] = {"s_l": 0.1066}                              # the same slice: a filled star
        map_figure(out, str(tmp_path / "map.png"), opt)
        assert drawn["face"] == "r"
    finally:
        plt.Figure.savefig = real_savefig
    # map.json: the optimum, its other variables and the slice by their keys, in their units
    from mlg_pin.report.studies import map_json
    doc = map_json(dict(out, optimum_SI=opt, failures=[], lock_ability_of_the_file_rad=-0.86))
    assert doc["optimum"]["k_N_per_m"] == 2000.0 and doc["optimum"]["l_u_m"] == 0.5
    assert doc["optimum"]["others"] == {"s_l_m": 0.1066} and doc["optimum"]["slice"] == {"s_l_m": 0.1066}
    assert doc["axes"]["k_N_per_m"] == a.tolist() and doc["lock_ability_of_the_file_deg"] == pytest.approx(
        math.degrees(-0.86), rel=1e-15)


def test_the_sentence_ranks_by_what_matters_and_calls_the_rest_negligible():
    """Issue 19 finding 7: "driven by k (0.97), delta_A_y (0.00), m2 (0.00)" ranked nothing."""
    from mlg_pin.studies.tolerance import driven_by
    out = dict(sobol_indices={"critical_unlock_force": {"k": dict(ST=0.97), "delta_A_y": dict(ST=0.0030),
                                                        "m2": dict(ST=0.0024), "l_u": dict(ST=0.02)}},
               spec=dict(tolerances=[dict(name=n) for n in ("k", "delta_A_y", "m2", "l_u")]))
    s = driven_by(out)
    assert s.startswith("it is driven by k (0.97), l_u (0.02) (total Sobol index)")
    assert "the other 2 tolerances are negligible (each below 0.01)" in s and "(0.00)" not in s


# ----------------------------------------------------------------------------- python -m mlg_pin.cli (issue 20)
@pytest.mark.parametrize("command, says", [("tolerance", "--spec SPEC.toml"), ("map", "--param NAME=LOW:HIGH:POINTS")])
def test_python_m_mlg_pin_cli_runs_the_studies_too(command, says):
    """Before: "invalid choice: 'tolerance'" (the __main__ guard sat before their registration)."""
    r = subprocess.run([sys.executable, "-m", "mlg_pin.cli", command, "--help"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and says in r.stdout and f"usage: mlg {command}" in r.stdout, r.stderr


# ----------------------------------------------------------------------------- one rule for --workers (finding 10)
@pytest.mark.parametrize("command", ["map", "tolerance"])
def test_workers_zero_is_refused_by_both_studies(tmp_path, capsys, command):
    extra = (["--param", "k=2000:8000:2", "--param", "l_u=0.3:0.4:2"] if command == "map"
             else ["--spec", "examples/tolerance_spec.toml"])
    rc, out, err = in_process(capsys, command, *extra, "--workers", "0", "--out", str(tmp_path / "o"))
    one_line(rc, err, "--workers: 0 is not in [1, 1024]")


# ----------------------------------------------------------------------------- a map where nothing solves
def test_a_map_where_no_point_solves_is_one_line_with_nothing_written(tmp_path):
    """Before: map.json and map.png written, then "min() arg is an empty sequence" (exit 2). A
    spring of at most 1 N/m locks no gear (the API says so at each point)."""
    out = tmp_path / "o"
    rc, stdout, err = mlg("map", "--param", "k=0:1:2", "--param", "l_u=0.3:0.31:2", "--out", str(out),
                          "--workers", "1", "--quiet", timeout=240)
    one_line(rc, err, "no point of the map solved")
    assert "nothing written" in err[0]
    assert not (out / "map.json").exists() and not (out / "map.png").exists()
    from mlg_pin import Gear
    from mlg_pin.analysis.branches import lock, structural_angle
    g = Gear.load()
    with pytest.raises(GearError, match="does not lock"):    # independent: the API finds no lock there
        lock(g, g.parameter_vector(k=1.0, l_u=0.31), structural_angle(g))
    # the same map again (issue 19 finding 8): the gear count and its time first, then "resuming"
    # (its chunks were kept), then the same one line
    rc, stdout, err = mlg("map", "--param", "k=0:1:2", "--param", "l_u=0.3:0.31:2", "--out", str(out),
                          "--workers", "1", timeout=240)
    assert err[0].startswith("mlg map: 4 gears to solve (2 x 2), about ") and "on 1 worker(s)" in err[0], err
    assert any(ln.startswith("mlg map: resuming") for ln in err[1:3]), err
    assert rc == 2 and err[-1].startswith("mlg: error: no point of the map solved"), err
    assert not (out / "map.json").exists()


def test_a_tolerance_study_where_no_gear_solves_is_one_line_with_nothing_written(tmp_path):
    """Issue 23 finding 7: a spring of 0.1-1 N/m (a legal law: above k's minimum) locks no gear;
    the study says so in one line and writes nothing (no tolerance.json of NaNs)."""
    spec = write(tmp_path, "[study]\nsobol_samples = 0\noutputs = ['critical_unlock_force']\n"
                           "[parameters]\nk = { uniform = ['-5999.9N/m', '-5999N/m'] }\n")
    out = tmp_path / "o"
    rc, stdout, err = mlg("tolerance", "--spec", spec, "--samples", "8", "--chunk", "8", "--workers", "1",
                          "--quiet", "--out", str(out), timeout=240)
    one_line(rc, err, "no gear of the study solved (8 failed; the first: ")
    assert "does not lock" in err[0] and "nothing written" in err[0]
    assert not (out / "tolerance.json").exists() and not (out / "tolerance_histograms.png").exists()
