"""Branch files as one checksummed, validated unit: crash safety, damage, validation, units.

Damage is done to real files on disk; crashes are simulated by making ``os.replace`` fail
(an exception, cleanup handlers run) or by ending the process inside it (``os._exit``, no
cleanup at all); every error must be one line naming the file.
"""
import base64
import hashlib
import json
import os
import pickle
import stat
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pytest

import continuation as cont
from continuation.branch import SpecialPoint

ROOT = Path(__file__).resolve().parents[1]


def tiny(units=None, scale=1.0):
    """A hand-made 3-point branch of M (state dimension 2, parameters M and k) with an LP."""
    x = scale * np.array([[0.1, -0.2], [0.15, -0.25], [0.2, -0.3]])
    p = np.array([[1.0, 5.0], [1.1, 5.0], [1.2, 5.0]])
    t = np.array([[0.6, 0.0, 0.8], [0.0, 0.6, 0.8], [0.8, 0.0, 0.6]])
    sp = [SpecialPoint(label="EP", index=0, x=x[0].copy(), p={"M": 1.0, "k": 5.0}, param="M",
                       observables={"theta": 0.1}, tangent=t[0].copy(), located=True, residual_norm=0.0,
                       stability=1.5, name="start"),
          SpecialPoint(label="LP", index=1, x=x[1].copy(), p={"M": 1.1, "k": 5.0}, param="M",
                       observables={"theta": 0.15}, tangent=t[1].copy(), located=True, residual_norm=1e-13,
                       stability=0.0, v=np.array([0.6, 0.8]), w=np.array([0.8, -0.6]),
                       quadratic_coefficient=-2.5, message="located by Newton"),
          SpecialPoint(label="EP", index=2, x=x[2].copy(), p={"M": 1.2, "k": 5.0}, param="M",
                       observables={"theta": 0.2}, tangent=t[2].copy(), located=True, residual_norm=float("nan"),
                       stability=None, name="end", message="reached M = 1.2 (upper bound)")]
    return cont.Branch(param="M", param_names=["M", "k"], x=x, p=p, arclength=np.array([0.0, 0.05, 0.1]),
                       tangent=t, observables={"theta": np.array([0.1, 0.15, 0.2])},
                       stability=np.array([1.5, 0.0, -1.0]), special_points=sp,
                       stop_reason="reached M = 1.2 (upper bound)", success=True, n_residual_evals=12,
                       n_jacobian_evals=7, n_steps=2, n_failed_steps=1, params=("M",), units=units or {})


# tiny() saved by the format-2 writer (the code before the units and the JSON checksum),
# zlib-compressed and base64-encoded: a real file of the previous version, not an imitation.
V2_JSON = """eNqtlN9v2yAQx9/zVyCeNmnNDLGbptJeJu1tjfY+VdGBzw2LAy7gpFnV/31g4yRt1FXZ+mCJ+8HxvQ9nHkeEVsauwdNrQqXRXukW
vDJ6/NWClsvPnH4KOQ1YWMeUm4O50LBGF5w/RyQFCF3REbmNKc6bZmERnNFxX1jJJZbkhnwhbMzJh7Zp0BJhWl1+7Gq6Vkp0sZ63
LUaPDvudKluoF7iBOoYY7wO/QBqhQO8D097vPDbRTGkVqBrLvZfttR/JTnpXSpdRKN63qlbCKuhVefBtzKad1M4nQK62YGPdFNRt
XceIEQ7tBkSNz+H4JXrYk2lQqtBTY5T2Q8pj+AitQWAdD/v2o8NJaFCFD8GT9WYTll1qVB4aGvf+yP2aFOMsGk8p9dmVkWNx7lCl
Vxbqj9nR3tpI8Fge7oLEG0x3ocO8dDuSpkBBBGR+1wkqemdsPx4egtYnAfctlDYMl1xIg1WlpELtD/RCRkDm4K7bSI+66CDd9g6w
FnYDtWA/0ETAg76L9aJ1O0qtvMD6/SVW9gpW9n5YizO5Mrxgk1Oye9wD2TegXvDhKo6gpvOJ2JE5bn34Nf+VcjI3w2L7V+4n48xf
4c7fjTs/E/sc5qfQD5M5UMf+DTh3mt98/v5v1NPLopvfC7cEXlzGM2c5k8hLDpVgmeDTospAwPTqkueV5DPI2IxnE5kVGRecTaYy
rGUpcpZPUV7lOR09/QEhdZ0c"""
V2_NPZ = """eNoL8GZm0WWAAEWGy6bicv+hgJVBhKFCL6+gkpFBgGEDVAmMnuwX6hsQychQxlCtnpJanFykbqWgbpNmoa6joJ6WX1RSlJgXn1+U
kgoSd0vMKU4FihdnJBakAvkaxjoKRpo6CrUKZAOuWTNBYKc9hD653xgMDttDXHdhP1TcHiJ+eX8Aijf3/5uxHtmbBYPVmxBXfIB6
S8QB4q2PcD7Ee5/hfFRv/m1iNYJ5kxfozcSi5JzUvPSSDJh3Z0CVzqCOdynzLNy7DAwQb660h8UyqrcaZ2XMg3mLG+itksS89NS8
EpinTkAVnqBSHBpTGIeQOHpsj+q5l3A+TB4mjkseNRAkX+ysQY7b4pLEpMyczJLKwR23P+DegiZttJy5O+8yK8xbnEBv5ScVxxsM
Vi/Bkies8IEVOqheam5Od0b2UnGBQTy8XJ0AVTaBGl4yop6XYOUqqld+1SdIwrzCD/UKWu4bbHGEK/ehekw4OlULNY4MB28codd1
qF4pmbGKCTWODAd7HOEqCVE9ZvLo4TT0OCob3HGEyys8ui+2o3ulfHAXCS+hpdxjtOSmL/FZHdUrRoO9dMPVKqw+HM6CmnOMBnvO
wd1WYGTSZUZt12+AtmtZkarfBkYQCY4vdC2gNjJ2Lc+BZAE2LaD25gxo6PCiaDkHtAel9YmuFdSmOwFttHGjaF3KxIDcwkPXCGoH
YbdzFTMDaqsIXSuorQHTyomitZGFAdHyQNcGqs8nQBM1qrYQYDjBa3d0baC6E2YbP4o2eTYG9JoUXTOofsJu5w+wZkPsdoLqAux2
HmZnQK8Z0DWDylvsds7hYECUvujaQGUbdm3pnAyIkg5dG6gcwa7NiIsBUaqgawPlWew+/AvVhuJDVjaQJB8QigFTxzVwSgMAaAdr
4g=="""


def _unpack(b64):
    return zlib.decompress(base64.b64decode("".join(b64.split())))


def assert_same(a, b):
    """Every array bit-exact and every field equal (NaN equal to NaN)."""
    for name in ("x", "p", "arclength", "tangent", "stability"):
        va, vb = getattr(a, name), getattr(b, name)
        assert (va is None) == (vb is None), name
        if va is not None:
            assert va.dtype == vb.dtype and np.array_equal(va, vb), name
    assert list(a.observables) == list(b.observables)
    for k in a.observables:
        assert np.array_equal(a.observables[k], b.observables[k]), k
    for f in ("param", "param_names", "stop_reason", "success", "n_residual_evals", "n_jacobian_evals",
              "n_steps", "n_failed_steps", "params", "kind", "status", "backward_status", "units"):
        assert getattr(a, f) == getattr(b, f), f
    assert len(a.special_points) == len(b.special_points)
    for s, t in zip(a.special_points, b.special_points):
        for f in ("label", "index", "p", "param", "observables", "located", "stability", "name",
                  "quadratic_coefficient", "message", "params"):
            assert getattr(s, f) == getattr(t, f), f
        assert s.residual_norm == t.residual_norm or (np.isnan(s.residual_norm) and np.isnan(t.residual_norm))
        for f in ("x", "tangent", "v", "w"):
            u, v = getattr(s, f), getattr(t, f)
            assert (u is None) == (v is None) and (u is None or np.array_equal(u, v)), f


def digest(meta):
    """The documented JSON checksum, computed here independently: SHA-256 of the canonical
    text (sorted keys, no spaces) of every field but json_sha256."""
    body = {k: v for k, v in meta.items() if k != "json_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def write_meta(path, meta, resign=True):
    if resign and "json_sha256" in meta:
        meta["json_sha256"] = digest(meta)
    Path(path).write_text(json.dumps(meta, indent=1))


def load_error(path, expected_file):
    """Load and return the error message; it must be one line naming ``expected_file``."""
    with pytest.raises(cont.BranchFileError) as ei:
        cont.Branch.load(path)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{expected_file}: "), msg
    assert ei.value.path == str(expected_file)
    assert isinstance(ei.value, cont.InputError) and isinstance(ei.value, cont.ContinuationError)
    return msg


# ------------------------------------------------------------------ round trip, versions, modes
def test_round_trip_is_exact_for_every_array_and_field_with_units(tmp_path):
    br = tiny(units={"M": "N*m", "theta": "rad"})
    npz, js = br.save(tmp_path / "b")
    back = cont.Branch.load(tmp_path / "b.npz")
    assert_same(br, back)
    assert back.units == {"M": "N*m", "theta": "rad"}
    assert sorted(os.listdir(tmp_path)) == ["b.json", "b.npz"]      # no temporary or pending file left
    meta = json.loads(Path(js).read_text())
    assert meta["format"] == "continuation.Branch/3"
    assert meta["npz_sha256"] == hashlib.sha256(Path(npz).read_bytes()).hexdigest()
    assert meta["json_sha256"] == digest(meta)


def test_real_branch_and_fold_curve_round_trip(tmp_path):
    prob = cont.Problem(lambda x, p: np.array([x[0] ** 3 - p[0] * x[0] - p[1]]), np.array([-1.5]),
                        {"a": 1.0, "b": -2.0}, jac_x=lambda x, p: np.array([[3 * x[0] ** 2 - p[0]]]),
                        observables={"x": lambda x, p: x[0]}, stability=lambda x, p: 3 * x[0] ** 2 - p[0])
    br = cont.continuation(prob, "b", cont.ContinuationSettings(ds=0.05, ds_max=0.2, bounds={"b": (-2, 2)}))
    fc = cont.fold_continuation(prob, br.points("LP")[0], params=("b", "a"),
                                opts=cont.ContinuationSettings(ds=0.05, ds_max=0.2, bounds={"a": (-1, 2)}))
    assert fc.tangent.shape[1] == fc.x.shape[1] + 2          # a fold curve's state is (x, p1)
    for b, name in ((br, "eq"), (fc, "fc"), (cont.Branch.join(br, br), "joined")):
        b.save(tmp_path / name)
        assert_same(b, cont.Branch.load(tmp_path / name))


def test_files_are_0644_whatever_mkstemp_makes(tmp_path):
    tiny().save(tmp_path / "b")
    tiny(scale=2.0).save(tmp_path / "b")                     # over an existing pair too
    for f in ("b.json", "b.npz"):
        assert stat.S_IMODE(os.stat(tmp_path / f).st_mode) == 0o644, f


def test_version_2_files_written_before_this_change_still_load(tmp_path):
    (tmp_path / "old.json").write_bytes(_unpack(V2_JSON))
    (tmp_path / "old.npz").write_bytes(_unpack(V2_NPZ))
    assert json.loads((tmp_path / "old.json").read_text())["format"] == "continuation.Branch/2"
    old = cont.Branch.load(tmp_path / "old")
    assert_same(tiny(), old)
    assert old.units == {}
    # validated although it has no JSON checksum: an edited index is caught by the range check
    meta = json.loads((tmp_path / "old.json").read_text())
    meta["special_points"][1]["index"] = 3
    write_meta(tmp_path / "old.json", meta)
    msg = load_error(tmp_path / "old", tmp_path / "old.json")
    assert "special point #1 (LP): 'index' 3 is not a point of the branch (0..2)" in msg


# ------------------------------------------------------------------ crashes between the writes
@pytest.mark.parametrize("failing_call", [1, 2, 3])
def test_save_failing_at_any_rename_leaves_a_pair_that_loads_whole(tmp_path, monkeypatch, failing_call):
    """os.replace raises on its n-th call during the save of a new branch over an old one:
    afterwards the old or the new branch loads, entirely, never a mix."""
    old, new = tiny(units={"M": "N*m"}), tiny(scale=3.0)
    old.save(tmp_path / "b")
    real, calls = os.replace, []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == failing_call:
            raise OSError(28, "No space left on device (simulated)")
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError, match="simulated"):
        new.save(tmp_path / "b")
    monkeypatch.setattr(os, "replace", real)
    got = cont.Branch.load(tmp_path / "b")
    # calls 1 and 2 come before the JSON is in place (the commit point): the old pair stands
    assert_same(old if failing_call <= 2 else new, got)
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".tmp_")]
    # the next save completes and leaves exactly the pair
    new.save(tmp_path / "b")
    assert_same(new, cont.Branch.load(tmp_path / "b"))
    assert sorted(os.listdir(tmp_path)) == ["b.json", "b.npz"]


def pending(folder):
    return [f for f in os.listdir(folder) if f.startswith(".b.npz.") and f.endswith(".pending")]


@pytest.mark.parametrize("dying_call", [1, 2, 3])
def test_process_killed_inside_a_rename_leaves_a_pair_that_loads_whole(tmp_path, dying_call):
    """The process ends (os._exit: no except, no finally) when os.replace is called for the
    n-th time, before that rename happens: a real crash at each point of the save."""
    old, new = tiny(units={"M": "N*m"}), tiny(scale=3.0)
    old.save(tmp_path / "b")
    new.save(tmp_path / "src")
    code = textwrap.dedent(f"""
        import os, continuation as cont
        new = cont.Branch.load({str(tmp_path / 'src')!r})
        real, n = os.replace, [0]
        def replace(src, dst):
            n[0] += 1
            if n[0] == {dying_call}:
                os._exit(17)
            real(src, dst)
        os.replace = replace
        new.save({str(tmp_path / 'b')!r})
        """)
    res = subprocess.run([sys.executable, "-c", code], cwd=str(ROOT), capture_output=True, text=True,
                         check=False)
    assert res.returncode == 17, res.stderr
    assert_same(old if dying_call <= 2 else new, cont.Branch.load(tmp_path / "b"))
    if dying_call == 3:
        assert pending(tmp_path)                 # what the load used
    new.save(tmp_path / "b")                     # the next save removes the pending NPZ the crash left
    assert not pending(tmp_path)
    # (a temporary file a crash cut short stays, hidden, as an orphan: no save can tell it from
    # another process's file being written)


def test_a_pair_mixed_by_the_old_two_rename_writer_fails_cleanly(tmp_path):
    """New NPZ next to the old JSON (what an interrupted version-2 save left): refused, not mixed."""
    tiny().save(tmp_path / "old")
    tiny(scale=3.0).save(tmp_path / "new")
    os.replace(tmp_path / "new.npz", tmp_path / "old.npz")
    msg = load_error(tmp_path / "old", tmp_path / "old.npz")
    assert "checksum" in msg and "the pair is inconsistent" in msg and "old.json" in msg


# ------------------------------------------------------------------ damaged files
def test_damaged_npz_is_refused_naming_it(tmp_path):
    tiny().save(tmp_path / "b")
    data = (tmp_path / "b.npz").read_bytes()
    (tmp_path / "b.npz").write_bytes(data[: len(data) // 2])                 # truncated
    assert "pair is inconsistent" in load_error(tmp_path / "b", tmp_path / "b.npz")
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0x01                                          # one bit of one byte
    (tmp_path / "b.npz").write_bytes(bytes(flipped))
    assert "checksum" in load_error(tmp_path / "b.json", tmp_path / "b.npz")
    os.unlink(tmp_path / "b.npz")
    assert "the pair is incomplete" in load_error(tmp_path / "b", tmp_path / "b.npz")


def test_edited_json_is_refused_by_its_checksum(tmp_path):
    tiny().save(tmp_path / "b")
    js = tmp_path / "b.json"
    meta = json.loads(js.read_text())
    edits = {"swapped param_names": lambda m: m.update(param_names=m["param_names"][::-1]),
             "edited index": lambda m: m["special_points"][1].update(index=2),
             "edited value": lambda m: m["special_points"][1]["p"].update(M=1.3)}
    for what, edit in edits.items():
        m = json.loads(json.dumps(meta))
        edit(m)
        write_meta(js, m, resign=False)         # the edit keeps the file well-formed JSON
        assert "does not match its checksum 'json_sha256'" in load_error(js, js), what
    text = json.dumps(meta, indent=1)
    i = text.index('"stop_reason": "reached M = 1.') + len('"stop_reason": "reached M = 1.')
    js.write_text(text[:i] + "3" + text[i + 1:])                               # one character changed
    assert "checksum" in load_error(js, js)
    # re-indenting does not change the content: still loads
    js.write_text(json.dumps(meta))
    assert_same(tiny(), cont.Branch.load(js))
    del meta["json_sha256"]
    write_meta(js, meta)
    assert "no 'json_sha256' checksum" in load_error(js, js)


@pytest.mark.parametrize("content, expected", [
    (b"", "empty file"), (b"  \n", "empty file"), (b"[]", "the top level is a list"),
    (b'"branch"', "the top level is a string"), (b"\xff\xfe{ }", "not UTF-8 text (byte 0xff at offset 0)"),
    (b'{"format": "continuation.Branch/3", ', "not valid JSON"), (b"{}", "not a branch file this version reads"),
    (b'{"format": "continuation.Branch/99"}', "format 'continuation.Branch/99'"),
])
def test_json_that_is_not_a_branch_file_is_named(tmp_path, content, expected):
    tiny().save(tmp_path / "b")
    (tmp_path / "b.json").write_bytes(content)
    assert expected in load_error(tmp_path / "b", tmp_path / "b.json")


def test_missing_json_is_named(tmp_path):
    assert "no such file" in load_error(tmp_path / "none", tmp_path / "none.json")


def test_version_99_of_a_saved_file_is_refused(tmp_path):
    tiny().save(tmp_path / "b")
    meta = json.loads((tmp_path / "b.json").read_text())
    meta["format"] = "continuation.Branch/99"
    write_meta(tmp_path / "b.json", meta)
    msg = load_error(tmp_path / "b", tmp_path / "b.json")
    assert "not a branch file this version reads" in msg and "Branch/99" in msg


# Edits of a checksummed file re-signed with the documented checksum: what a buggy writer
# could produce; validation alone must catch each.
JSON_EDITS = [
    (lambda m: m.pop("n_steps"), "missing 'n_steps'"),
    (lambda m: m.update(n_steps="2"), "'n_steps' must be a non-negative integer, not a string '2'"),
    (lambda m: m.update(success=1), "'success' must be true or false"),
    (lambda m: m.update(extra=1), "unknown 'extra'"),
    (lambda m: m.update(param_names=["M", "M"]), "'param_names' lists 'M' twice"),
    (lambda m: m.update(param="q"), "'param' 'q' is not in 'param_names'"),
    (lambda m: m.update(param_names=["M", "k", "c"]), "one column per name of 'param_names'"),
    (lambda m: m.update(observable_names=["theta", "phi"]), "no array 'obs_1'"),
    (lambda m: m.update(status="done"), "'status' must be a stop status code"),
    (lambda m: m.update(kind="orbits"), "'kind' must be 'equilibria' or 'folds'"),
    (lambda m: m.update(units={"speed": "m/s"}), "units: 'speed' is neither a parameter"),
    (lambda m: m.update(units={"M": 3}), "is not a name with a non-empty unit string"),
    (lambda m: m["special_points"][1].update(index=3), "special point #1 (LP): 'index' 3 is not a point"),
    (lambda m: m["special_points"][1].update(index=-1), "'index' must be a non-negative integer"),
    (lambda m: m["special_points"][1].update(label="XX"), "'label' must be one of"),
    (lambda m: m["special_points"][1]["p"].pop("M"), "special point #1 (LP): 'p' has no value of 'M'"),
    (lambda m: m["special_points"][1]["observables"].update(phi=1.0), "'observables' has 'phi'"),
    (lambda m: m["special_points"][1].update(arrays=["x"]), "array 'sp1_tangent', 'sp1_v', 'sp1_w' is not"),
    (lambda m: m["special_points"].append([]), "special point #3: must be an object, not a list"),
]


@pytest.mark.parametrize("edit, expected", JSON_EDITS)
def test_inconsistent_json_is_refused_by_validation(tmp_path, edit, expected):
    tiny().save(tmp_path / "b")
    meta = json.loads((tmp_path / "b.json").read_text())
    edit(meta)
    write_meta(tmp_path / "b.json", meta)
    where = tmp_path / ("b.npz" if expected.startswith(("no array", "array")) else "b.json")
    assert expected in load_error(tmp_path / "b", where)


NPZ_EDITS = [
    (lambda a: a.update(p=a["p"][:2]), "array 'p' has shape (2, 2), expected (3, 2)"),
    (lambda a: a.update(tangent=a["tangent"][:, :2]), "array 'tangent' has shape (3, 2), expected (3, 3)"),
    (lambda a: a.update(obs_0=a["obs_0"][:2]), "observable 'theta', one value per point"),
    (lambda a: a.update(stability=a["stability"][None]), "array 'stability' has shape (1, 3)"),
    (lambda a: a.update(sp1_v=np.ones(3)), "special point #1's v"),
    (lambda a: a.update(x=a["x"].ravel()), "array 'x' has shape (6,)"),
    (lambda a: a.update(x=a["x"].astype(str)), "array 'x' is not real numbers"),
    (lambda a: a.update(extra=np.ones(1)), "array 'extra' is not described by the JSON"),
]


@pytest.mark.parametrize("edit, expected", NPZ_EDITS)
def test_inconsistent_arrays_are_refused_by_validation(tmp_path, edit, expected):
    tiny().save(tmp_path / "b")
    with np.load(tmp_path / "b.npz") as z:
        arrays = {k: z[k] for k in z.files}
    edit(arrays)
    np.savez(tmp_path / "b.npz", **arrays)
    meta = json.loads((tmp_path / "b.json").read_text())
    meta["npz_sha256"] = hashlib.sha256((tmp_path / "b.npz").read_bytes()).hexdigest()
    write_meta(tmp_path / "b.json", meta)
    where = tmp_path / ("b.json" if "param_names" in expected else "b.npz")
    assert expected in load_error(tmp_path / "b", where)


@pytest.mark.parametrize("content", [b"garbage", b"PK\x03\x04 torn zip"])
def test_an_npz_that_is_no_archive_is_named_even_with_a_matching_checksum(tmp_path, content):
    tiny().save(tmp_path / "b")
    (tmp_path / "b.npz").write_bytes(content)
    meta = json.loads((tmp_path / "b.json").read_text())
    meta["npz_sha256"] = hashlib.sha256(content).hexdigest()
    write_meta(tmp_path / "b.json", meta)
    assert "not a readable NPZ archive" in load_error(tmp_path / "b", tmp_path / "b.npz")


def test_save_refuses_a_branch_that_would_not_load_and_writes_nothing(tmp_path):
    br = tiny()
    br.special_points[1].index = 7
    with pytest.raises(cont.BranchFileError, match=r"b\.json: not saved.*'index' 7 is not a point"):
        br.save(tmp_path / "b")
    assert os.listdir(tmp_path) == []


def test_branch_file_error_pickles():
    e = pickle.loads(pickle.dumps(cont.BranchFileError("/d/b.json", "bad\nthing")))
    assert (str(e), e.path) == ("/d/b.json: bad thing", "/d/b.json")


# ------------------------------------------------------------------ units
def test_units_are_kept_by_join_subset_upto_and_printed():
    br = tiny(units={"M": "N*m", "theta": "rad"})
    assert tiny().units == {}
    for part in (br.subset([2, 1]), br.upto(1), cont.Branch.join(br, br)):
        assert part.units == {"M": "N*m", "theta": "rad"}
    assert cont.Branch.join(tiny(units={"k": "N/m"}), br).units == {"k": "N/m", "M": "N*m", "theta": "rad"}
    with pytest.raises(cont.InputError, match="'M' different units"):
        cont.Branch.join(tiny(units={"M": "kN*m"}), br)
    assert "  #1 LP at M = 1.1 N*m  theta = 0.15 rad" in str(br).splitlines()
    # without units the summary is what it always was
    assert str(tiny()) == ("Branch of M, 3 points, stopped: reached M = 1.2 (upper bound)\n"
                           " evaluations: 12 residual, 7 Jacobian; steps: 2 accepted, 1 rejected\n"
                           " special points:\n"
                           "  #1 LP at M = 1.1  theta = 0.15")


@pytest.mark.parametrize("units, expected", [({"speed": "m/s"}, "neither a parameter"),
                                             ({"M": ""}, "non-empty unit string"),
                                             (["M"], "units must be a dict")])
def test_bad_units_are_refused_when_the_branch_is_made(units, expected):
    with pytest.raises(cont.InputError, match=expected):
        tiny(units=units)


def test_metadata_round_trips_and_only_json_values_are_accepted(tmp_path):
    """``Branch.metadata`` (what made a branch: e.g. the model file and its hash) is saved,
    checksummed and loaded; a value JSON would not write back unchanged is refused at once."""
    import continuation
    br = tiny()
    br.metadata = {"model_file": "gear.urdf", "sha256": "ab" * 32, "xacro_args": {"l4": "0.3284"}, "n": [1, 2.5]}
    br.save(str(tmp_path / "b"))
    back = continuation.Branch.load(str(tmp_path / "b"))
    assert back.metadata == br.metadata
    for bad in ({"x": float("nan")}, {"x": object()}, {1: "a"}, {"x": (1, 2)}):
        with pytest.raises(continuation.InputError):
            br.metadata = bad
            br.__post_init__()
