"""Hostile branch files for `mlg view` (issue 23 items 2, 4, 9, 10): a data file never names code
to run or a file to read, a consistent forgery is refused in one line, memory stays bounded.

Each forgery is written with `Branch.save`, so its checksums are right: only a check of the
branch against the gear it is drawn on (its model's sha256 and xacro args, its parameter names,
every point an equilibrium of that gear, its angles those of its states) can refuse it.
"""
import hashlib
import io
import json
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

import continuation
from continuation import Branch, BranchFileError
from mlg_pin.viewer import branch_page

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLANAR = os.path.join(ROOT, "urdf", "planar_overcentre.urdf")

# A xacro whose evaluation runs a shell command: the expression reaches xacro's own module
# globals through a running generator's frame (xacro's sandbox only forbids names with "__")
# and calls os.system.  It really does escape: see test_the_crafted_xacro_does_run_code_when_evaluated.
EVIL_XACRO = textwrap.dedent("""\
    <?xml version="1.0"?>
    <robot name="evil" xmlns:xacro="http://www.ros.org/wiki/xacro">
      <xacro:property name="boom" value="${[(g := (g.gi_frame.f_back.f_back.f_globals for _ in [None])), [*g]][1][0]['os'].system('touch MARKER')}"/>
      <link name="${boom}"/>
    </robot>
    """)


def _mlg(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "mlg_pin.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _one_error_line(r):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("mlg: error: "), (r.returncode, r.stderr)
    return lines[0]


@pytest.fixture(scope="module")
def case_branch(gear):
    from mlg_pin.analysis.unlock import unlock_case
    br = unlock_case(gear, 3500.0).branches["above"]
    br.metadata = {**br.metadata, **gear.provenance(), "made_by": "mlg analyze"}
    return br


def _save(br, tmp_path, name, **changes):
    b = Branch.load(br.save(str(tmp_path / "orig"))[1])          # a copy
    for k, v in changes.items():
        setattr(b, k, v)
    b.save(str(tmp_path / name))
    return str(tmp_path / name)


def _refused(stem, match):
    with pytest.raises(branch_page.BranchFileMismatch, match=match) as e:
        branch_page.gear_for_branch_files([stem])
    assert "\n" not in str(e.value)


# ----------------------------------------------------------------------------- item 2: no code
def test_the_crafted_xacro_does_run_code_when_evaluated(tmp_path):
    """The premise of the tests below: evaluating this xacro creates the marker file."""
    import xacro
    (tmp_path / "evil.urdf.xacro").write_text(EVIL_XACRO)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        xacro.process_file("evil.urdf.xacro")
    finally:
        os.chdir(cwd)
    assert (tmp_path / "MARKER").exists()


@pytest.mark.parametrize("relative", [False, True], ids=["absolute", "relative"])
def test_mlg_view_never_evaluates_a_xacro_named_in_a_branch_file(case_branch, tmp_path, relative):
    """The branch names the crafted xacro as its model (with that file's sha256, as a forger would
    write it): `mlg view` draws on the bundled gear, so the branch is refused as another gear's
    in one line, and the xacro is never evaluated (no marker, wherever the command runs)."""
    evil = tmp_path / "evil.urdf.xacro"
    evil.write_text(EVIL_XACRO)
    sha = hashlib.sha256(evil.read_bytes()).hexdigest()
    stem = _save(case_branch, tmp_path, "forged", metadata={
        **case_branch.metadata, "model_file": "evil.urdf.xacro" if relative else str(evil), "sha256": sha})
    r = _mlg("view", stem, "--no-block", cwd=str(tmp_path))
    assert not (tmp_path / "MARKER").exists(), "the xacro named in the branch file was evaluated"
    assert not os.path.exists(os.path.join(ROOT, "MARKER"))
    line = _one_error_line(r)
    assert "another model file" in line and "--urdf" in line


def test_a_model_file_named_in_a_branch_is_never_opened(case_branch, tmp_path):
    """model_file = /dev/zero (it grew to 22.8 GB when it was read) or a FIFO (opening it for
    reading would block): the branch of the bundled gear is drawn on the bundled gear, quickly."""
    fifo = str(tmp_path / "fifo.urdf.xacro")
    os.mkfifo(fifo)
    for i, named in enumerate(("/dev/zero", fifo)):
        stem = _save(case_branch, tmp_path, f"named{i}", metadata={**case_branch.metadata, "model_file": named})
        gear, views = branch_page.gear_for_branch_files([stem])
        assert gear.description.sha256 == case_branch.metadata["sha256"] and len(views) == 1
    r = _mlg("view", str(tmp_path / "named1"), "--no-block", timeout=60)
    assert r.returncode == 0, r.stderr
    assert "mlg viewer: http://127.0.0.1:" in r.stdout


def test_a_branch_is_drawn_on_the_gear_the_user_names(gear, case_branch, tmp_path):
    """--urdf names the gear; a branch of another gear (here: the bundled gear's branch shown on
    the planar over-centre lock) is refused in one line naming --urdf."""
    stem = _save(case_branch, tmp_path, "case")
    line = _one_error_line(_mlg("view", stem, "--urdf", PLANAR, "--no-block"))
    assert "another model file" in line


# ----------------------------------------------------------------------------- item 9: forgeries
def test_a_planar_overcentre_branch_relabelled_as_the_landing_gear_is_refused(gear, tmp_path):
    from mlg_pin import Gear
    from mlg_pin.analysis.trace import trace
    planar = Gear.load(PLANAR)
    p = planar.parameter_vector()
    br = trace(planar, "hinge_moment", np.radians(100.0), p, max_steps=15, one_way=True).branch
    assert len(br) > 5
    br.metadata = {**gear.provenance(), "made_by": "mlg analyze"}       # claims the bundled gear
    br.save(str(tmp_path / "planar"))
    _refused(str(tmp_path / "planar"), "not a branch of this gear|are not this gear's")


def test_reversed_param_names_are_refused(case_branch, tmp_path):
    stem = _save(case_branch, tmp_path, "rev", param_names=list(case_branch.param_names)[::-1],
                 units={})
    _refused(stem, "parameters .* are not this gear's")


def test_reversed_param_names_with_their_columns_are_refused(case_branch, tmp_path):
    """The same numbers, each column under its own name but in another order: the columns are
    the gear's parameters only in the gear's order (the page indexes them so)."""
    stem = _save(case_branch, tmp_path, "rev2", param_names=list(case_branch.param_names)[::-1],
                 p=case_branch.p[:, ::-1].copy(), units={})
    _refused(stem, "parameters .* are not this gear's")


def test_swapped_observables_are_refused(case_branch, tmp_path):
    obs = case_branch.observables
    stem = _save(case_branch, tmp_path, "swap", observables={"theta_ov": obs["theta1"], "theta1": obs["theta_ov"]})
    _refused(stem, r"records theta_ov = .* where its state gives")


@pytest.mark.parametrize("what", ["x", "p", "theta_ov"])
def test_nan_arrays_are_refused(case_branch, tmp_path, what):
    if what == "theta_ov":
        obs = {k: np.array(v, float) for k, v in case_branch.observables.items()}
        obs["theta_ov"][7] = np.nan
        stem = _save(case_branch, tmp_path, "nan", observables=obs)
    else:
        a = np.array(getattr(case_branch, what), float)
        a[7, 0] = np.nan
        stem = _save(case_branch, tmp_path, "nan", **{what: a})
    _refused(stem, "not a finite number")


def test_a_point_moved_off_the_equilibrium_is_refused(case_branch, tmp_path):
    x = np.array(case_branch.x, float)
    x[11, -1] += 5.0                        # 5 N more in one constraint force
    stem = _save(case_branch, tmp_path, "moved", x=x)
    _refused(stem, "point 11 is not an equilibrium of this gear")


def test_a_forged_moment_column_is_refused(case_branch, gear, tmp_path):
    p = np.array(case_branch.p, float)
    p[:, gear.param_index("M_act")] *= 1.01
    stem = _save(case_branch, tmp_path, "moment", p=p)
    _refused(stem, "is not an equilibrium of this gear")


def test_a_branch_rewritten_as_format_2_without_its_checksum_is_refused(case_branch, tmp_path):
    stem = _save(case_branch, tmp_path, "v3")
    meta = json.loads(open(stem + ".json").read())
    for k in ("json_sha256", "units", "metadata"):
        del meta[k]
    meta["format"] = "continuation.Branch/2"
    with open(stem + ".json", "w") as f:
        json.dump(meta, f)
    assert len(Branch.load(stem)) == len(case_branch)            # the API still reads format 2
    _refused(stem, "records no model sha256")


def test_other_xacro_args_are_refused(case_branch, tmp_path):
    stem = _save(case_branch, tmp_path, "args", metadata={**case_branch.metadata, "xacro_args": {"l4": "0.3"}})
    _refused(stem, "xacro args")


def test_the_real_branch_is_drawn(case_branch, tmp_path):
    stem = _save(case_branch, tmp_path, "real")
    gear, views = branch_page.gear_for_branch_files([stem + ".json"])
    assert views[0].id == "real" and np.array_equal(views[0].branch.x, case_branch.x)


# ----------------------------------------------------------------------------- item 4: memory
def _bomb(br, tmp_path, n_bytes):
    """A consistent pair whose NPZ inflates its 'x' to n_bytes of zeros (deflate: ~1000:1)."""
    stem = _save(br, tmp_path, "bomb")
    meta = json.loads(open(stem + ".json").read())
    n_rows = n_bytes // (8 * br.x.shape[1])
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        with np.load(stem + ".npz") as z:
            for k in z.files:
                if k == "x":
                    with zf.open("x.npy", "w", force_zip64=True) as fh:
                        np.lib.format.write_array_header_1_0(
                            fh, {"descr": "<f8", "fortran_order": False, "shape": (n_rows, br.x.shape[1])})
                        left, chunk = n_rows * br.x.shape[1] * 8, bytes(2**24)
                        while left > 0:
                            fh.write(chunk[:left])
                            left -= len(chunk)
                else:
                    with zf.open(k + ".npy", "w") as fh:
                        np.lib.format.write_array(fh, z[k])
    data = buf.getvalue()
    with open(stem + ".npz", "wb") as f:
        f.write(data)
    meta["npz_sha256"] = hashlib.sha256(data).hexdigest()
    from continuation.branch_io import _json_digest
    meta["json_sha256"] = _json_digest(meta)
    with open(stem + ".json", "w") as f:
        json.dump(meta, f)
    return stem, len(data)


_PEAK = textwrap.dedent("""\
    import resource, sys
    from mlg_pin import cli
    import continuation
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    code = cli.main(["view", sys.argv[1], "--no-block"])
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(code, (after - before) / 1024.0)
    """)


def test_a_zip_bomb_npz_is_refused_before_it_is_inflated(case_branch, tmp_path):
    stem, size = _bomb(case_branch, tmp_path, 320 * 2**20)
    assert size < 4 * 2**20                      # a few MB on disk, 320 MB inflated
    r = subprocess.run([sys.executable, "-c", _PEAK, stem], capture_output=True, text=True, timeout=120)
    code, growth_mb = r.stdout.split()
    print(f"zip bomb: {size} bytes on disk; peak RSS growth {growth_mb} MB")
    assert float(growth_mb) < 200, f"peak RSS grew by {growth_mb} MB"
    assert code == "2" and "decompressed, more than a branch file may hold" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    with pytest.raises(BranchFileError, match="decompressed, more than a branch file may hold"):
        Branch.load(stem)


def test_an_npy_header_larger_than_its_member_is_refused(case_branch, tmp_path):
    """A member declaring a small size whose header claims a huge array: numpy would allocate
    the header's shape; refused from the header alone."""
    stem = _save(case_branch, tmp_path, "hdr")
    meta = json.loads(open(stem + ".json").read())
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf, np.load(stem + ".npz") as z:
        for k in z.files:
            b = io.BytesIO()
            if k == "x":
                np.lib.format.write_array_header_1_0(b, {"descr": "<f8", "fortran_order": False,
                                                         "shape": (10**8, 11)})
            else:
                np.lib.format.write_array(b, z[k])
            zf.writestr(k + ".npy", b.getvalue())
    data = buf.getvalue()
    open(stem + ".npz", "wb").write(data)
    meta["npz_sha256"] = hashlib.sha256(data).hexdigest()
    from continuation.branch_io import _json_digest
    meta["json_sha256"] = _json_digest(meta)
    open(stem + ".json", "w").write(json.dumps(meta))
    with pytest.raises(BranchFileError, match="declares an array of 8800000000 bytes"):
        Branch.load(stem)


@pytest.mark.parametrize("which", ["json", "npz"])
def test_a_device_or_fifo_as_a_branch_file_is_never_read(case_branch, tmp_path, which):
    stem = _save(case_branch, tmp_path, "dev")
    os.unlink(f"{stem}.{which}")
    os.symlink("/dev/zero", f"{stem}.{which}")
    with pytest.raises(BranchFileError, match="not a regular file"):
        Branch.load(stem)
    os.unlink(f"{stem}.{which}")
    os.mkfifo(f"{stem}.{which}")                  # opening it blocking would hang
    with pytest.raises(BranchFileError, match="not a regular file"):
        Branch.load(stem)


def test_json_size_and_depth_are_bounded_before_parsing(tmp_path, monkeypatch):
    from continuation import branch_io
    (tmp_path / "deep.json").write_text('{"format": "continuation.Branch/3", "x": ' + "[" * 100000 + "]" * 100000 + "}")
    with pytest.raises(BranchFileError, match="nested deeper than 32 levels"):
        Branch.load(str(tmp_path / "deep"))
    # brackets inside strings are no nesting
    assert branch_io._json_depth_problem('{"a": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[\\"[[[["}') is None
    monkeypatch.setattr(branch_io, "MAX_JSON_BYTES", 1000)
    (tmp_path / "big.json").write_text("{" + " " * 2000 + "}")
    with pytest.raises(BranchFileError, match="2002 bytes, more than a branch JSON may have"):
        Branch.load(str(tmp_path / "big"))


@pytest.mark.parametrize("path", [123, None, 1.5, ["a"]])
def test_branch_load_of_a_non_path_is_an_input_error(path):
    with pytest.raises(continuation.InputError, match="the path must be a str or os.PathLike"):
        Branch.load(path)
