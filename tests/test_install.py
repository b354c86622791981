"""Installed anywhere: the package as a user gets it (sdist -> wheel -> a fresh venv) works from a
folder outside the repository, with its bundled gears found by importlib.resources.

The fresh venv gets the test venv's third-party packages (Pinocchio, numpy, ...) through a .pth
line, so nothing is downloaded; the test venv's editable mlg_pin is not visible there (an editable
install lives in a finder hook that only the test venv's own site start-up runs), and the test
asserts that what is imported is the fresh venv's copy.  Independent numbers: the file list of the
source tree, pyproject.toml's version, and the critical unlock force of the in-repo package."""
import json
import os
import re
import shutil
import site
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
import zipfile

import pytest
from packaging.requirements import Requirement

import mlg_pin

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
with open(os.path.join(ROOT, "pyproject.toml"), "rb") as _f:
    PYPROJECT = tomllib.load(_f)
VERSION = PYPROJECT["project"]["version"]
DATA = os.path.join(ROOT, "mlg_pin", "data")
#: the gears the package ships (README, docs/model.md): the gear, its xacro source, a second mechanism
BUNDLED = ("mlg.urdf", "mlg.urdf.xacro", "nlg.urdf", "nlg.urdf.xacro", "planar_overcentre.urdf")
#: what the build copies beside the sources is never wanted in the copy it builds from
JUNK = (".venv", ".git", "out", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", "artifacts")


def _run(cmd, cwd, timeout=300):
    """Run outside the repository, with nothing pointing Python at the checkout."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env.update(PYTHONNOUSERSITE="1", PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} -> {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r.stdout + r.stderr


def _xacro_includes(path: str) -> list[str]:
    """Files a xacro includes (relative to it): they must ship beside it."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    return re.findall(r"<xacro:include\b[^>]*\bfilename\s*=\s*[\"']([^\"']+)[\"']", text)


def _git_files(*args: str) -> set[str]:
    out = subprocess.run(["git", "-C", ROOT, "ls-files", "-z", *args], capture_output=True, check=True).stdout
    return {p.decode() for p in out.split(b"\0") if p}


def _copy_sources(dst: str) -> None:
    """The working tree as git sees it (tracked files, and new ones not yet added inside the
    packages; not a user's output folders), symlinks kept; without git, the tree minus build junk."""
    try:
        files = _git_files("--cached") | {p for p in _git_files("--others", "--exclude-standard")
                                          if p.startswith(("mlg_pin/", "continuation/"))}
    except (OSError, subprocess.CalledProcessError):
        shutil.copytree(ROOT, dst, symlinks=True, ignore=shutil.ignore_patterns(*JUNK), dirs_exist_ok=True)
        return
    for rel in sorted(files):
        src, to = os.path.join(ROOT, rel), os.path.join(dst, rel)
        if not os.path.lexists(src):  # deleted in the working tree, not yet in the index
            continue
        os.makedirs(os.path.dirname(to), exist_ok=True)
        if os.path.islink(src):
            os.symlink(os.readlink(src), to)
        elif os.path.isfile(src):
            shutil.copy2(src, to)


def _dependency_pth_lines() -> list[str]:
    """A .pth that shows the test venv's third-party packages to another venv: its site folders,
    and the lines of their own .pth files (Pinocchio's cmeel prefix is added by one), except the
    hook of the editable mlg-pin, which would put the checkout's package back in front."""
    dirs = [p for p in dict.fromkeys(site.getsitepackages() + [sysconfig.get_paths()["purelib"]]) if os.path.isdir(p)]
    lines = list(dirs)
    for d in dirs:
        for name in sorted(os.listdir(d)):
            if not name.endswith(".pth"):
                continue
            with open(os.path.join(d, name), encoding="utf-8") as f:
                text = f.read()
            if "mlg_pin" in name or "mlg_pin" in text:
                continue
            for line in text.splitlines():
                line = line.strip()
                if line and not line.startswith("#"):
                    lines.append(line if line.startswith(("import ", "import\t")) else os.path.join(d, line))
    return lines


# ------------------------------------------------------------------ the clone's layout, in process
def test_bundled_gears_live_in_the_package_once():
    from mlg_pin.model.exact import BUNDLED_FILES, bundled_file, is_bundled

    assert set(BUNDLED_FILES) == set(BUNDLED)
    # one copy of each bundled file: urdf/ of the clone is the package's data folder, not a twin
    assert os.path.realpath(os.path.join(ROOT, "urdf")) == os.path.realpath(DATA)
    for name in BUNDLED_FILES:
        path = bundled_file(name)
        assert os.path.isfile(path) and os.path.samefile(path, os.path.join(DATA, name)), name
        assert os.path.samefile(path, os.path.join(ROOT, "urdf", name)), name
    for inc in _xacro_includes(bundled_file("mlg.urdf.xacro")):
        assert os.path.isfile(os.path.join(DATA, inc)), f"the xacro includes {inc}, not in mlg_pin/data/"
    assert mlg_pin.bundled_urdf() == bundled_file("mlg.urdf")
    assert is_bundled(os.path.join(ROOT, "urdf", "mlg.urdf")) and not is_bundled(bundled_file("mlg.urdf.xacro"))
    with pytest.raises(mlg_pin.GearFileError, match="ships"):
        bundled_file("nope.urdf")


def test_the_bundled_gear_by_its_clone_path_is_still_the_bundled_gear():
    # summary.json says "bundled" (and the report explains the paper's differences) for urdf/mlg.urdf
    # of a clone too, although the package's own path is mlg_pin/data/mlg.urdf
    from mlg_pin import Gear
    from mlg_pin.report.analyze import gear_identity
    assert gear_identity(Gear.load(os.path.join(ROOT, "urdf", "mlg.urdf")))["bundled"] is True
    assert gear_identity(Gear.load(os.path.join(ROOT, "urdf", "planar_overcentre.urdf")))["bundled"] is False


def test_version_is_the_distributions(capsys):
    from mlg_pin.cli import main
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"mlg {VERSION}"
    assert mlg_pin.__version__ == VERSION


# ------------------------------------------------------------------ built, installed, run elsewhere
@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(fresh venv's python, its bin folder, a folder outside the repository, every build/install log)."""
    work = tmp_path_factory.mktemp("install")
    # a wheel built offline with the test venv's build backend: it must be one that pyproject accepts
    for req in map(Requirement, PYPROJECT["build-system"]["requires"]):
        from importlib.metadata import PackageNotFoundError, version
        try:
            have = version(req.name)
        except PackageNotFoundError:
            have = None
        assert have is not None and req.specifier.contains(have, prereleases=True), \
            f"the build needs {req} (have {have}): pip install -e '.[test]'"
    src, sdist_dir, wheel_dir = work / "src", work / "sdist", work / "wheel"
    for d in (src, sdist_dir, wheel_dir):
        d.mkdir()
    _copy_sources(str(src))
    log = _run([sys.executable, "-c", "import sys; from setuptools import build_meta as b; "
                "print(b.build_sdist(sys.argv[1]))", str(sdist_dir)], cwd=src)
    (sdist,) = os.listdir(sdist_dir)
    with tarfile.open(sdist_dir / sdist) as tar:
        # the "data" filter (refuses links out of the tree) where this Python has it (3.11.4+)
        tar.extractall(work / "unpacked", **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
        sdist_names = tar.getnames()
    (unpacked,) = os.listdir(work / "unpacked")
    # the wheel from the sdist, as `python -m build` or `pip install mlg-pin-X.tar.gz` makes it
    log += _run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "--no-build-isolation", "--no-index",
                 "-w", str(wheel_dir), str(work / "unpacked" / unpacked)], cwd=work)
    (wheel,) = [w for w in os.listdir(wheel_dir) if w.endswith(".whl")]
    with zipfile.ZipFile(wheel_dir / wheel) as z:
        wheel_names = z.namelist()
    venv = work / "fresh"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=work)
    py = venv / "bin" / "python"
    # installed while the fresh venv sees nothing else, so pip finds no other mlg-pin to replace
    log += _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index",
                 str(wheel_dir / wheel)], cwd=work)
    purelib = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'], end='')"], cwd=work)
    with open(os.path.join(purelib, "_mlg_test_deps.pth"), "w") as f:
        f.write("\n".join(_dependency_pth_lines()) + "\n")
    elsewhere = work / "elsewhere"
    elsewhere.mkdir()
    return dict(py=str(py), bin=str(venv / "bin"), purelib=purelib, cwd=str(elsewhere), log=log,
                sdist_names=sdist_names, wheel_names=wheel_names)


def test_build_and_install_print_no_deprecation(installed):
    bad = [line for line in installed["log"].splitlines() if "deprecat" in line.lower()]
    assert not bad, "\n".join(bad)


def test_sdist_and_wheel_ship_the_bundled_gears(installed):
    includes = _xacro_includes(os.path.join(ROOT, "urdf", "mlg.urdf.xacro"))
    for name in (*BUNDLED, *includes):
        assert f"mlg_pin/data/{name}" in installed["wheel_names"], name
        assert any(n.endswith(f"/mlg_pin/data/{name}") for n in installed["sdist_names"]), name


def test_installed_package_runs_from_another_folder(installed, gear):
    from mlg_pin.unlock import critical_unlock

    py, cwd, purelib = installed["py"], installed["cwd"], os.path.realpath(installed["purelib"])
    probe = ("import json, continuation, mlg_pin\n"
             "from mlg_pin.unlock import critical_unlock\n"
             "g = mlg_pin.Gear.load()\n"
             "gx = mlg_pin.Gear.load(mlg_pin.bundled_urdf() + '.xacro')\n"
             "print(json.dumps(dict(mlg_pin=mlg_pin.__file__, continuation=continuation.__file__,\n"
             "    urdf=str(g.description.path), version=mlg_pin.__version__,\n"
             "    F_uc=critical_unlock(g).critical_unlock_force, F_uc_xacro=critical_unlock(gx).critical_unlock_force)))\n")
    got = json.loads(_run([py, "-c", probe], cwd=cwd).strip().splitlines()[-1])
    for key in ("mlg_pin", "continuation", "urdf"):
        assert os.path.realpath(got[key]).startswith(purelib + os.sep), (key, got[key])
        assert not os.path.realpath(got[key]).startswith(ROOT + os.sep), (key, got[key])
    assert got["version"] == VERSION
    ref = critical_unlock(gear).critical_unlock_force  # the in-repo package on the same gear
    assert got["F_uc"] == pytest.approx(ref, rel=1e-9)
    assert got["F_uc_xacro"] == pytest.approx(ref, rel=1e-9)  # the shipped xacro expands to the shipped URDF

    mlg = os.path.join(installed["bin"], "mlg")
    assert _run([mlg, "--version"], cwd=cwd).strip() == f"mlg {VERSION}"
    info = _run([mlg, "info"], cwd=cwd)
    assert f"gear 'main_landing_gear' from {os.path.join(installed['purelib'], 'mlg_pin', 'data', 'mlg.urdf')}" in info
    assert "spring lock_spring: stiffness k (= 6000 N/m)" in info
    check = _run([mlg, "check"], cwd=cwd)
    assert "FAIL" not in check and check.count("PASS") >= 8, check
    planar = _run([mlg, "info", "--urdf", os.path.join(installed["purelib"], "mlg_pin", "data",
                                                      "planar_overcentre.urdf")], cwd=cwd)
    assert "gear 'planar_overcentre_lock'" in planar
