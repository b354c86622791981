"""The error model: a user's mistake is one line and exit code 2; anything else is a bug, shown
with its traceback, and exit code 1.

Every error mlg-pin raises on purpose is an ``mlg_pin.errors.MlgError`` (not a ``ValueError``);
the command line catches it, and continuation's ``ContinuationError`` (the other package's
base), at one place.  A ``ValueError``, ``KeyError``, ``TypeError`` or ``ArithmeticError`` that
escapes an analysis was not raised on purpose: printing it as "mlg: error: ..." would hide a bug
behind what reads as the user's fault.
"""
import os
import subprocess
import sys
import textwrap

import pytest

import continuation
import mlg_pin.analysis.trace
import mlg_pin.errors as errors
import mlg_pin.report.info
from mlg_pin import cli
from test_cli_hardening import one_error_line, run_main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_SCRIPT = os.path.join(os.path.dirname(sys.executable), "mlg")
MLG = [_SCRIPT] if os.path.exists(_SCRIPT) else [sys.executable, "-m", "mlg_pin.cli"]


def assert_one_line_user_error(rc, err):
    one_error_line(rc, err)
    assert "Traceback" not in err


def assert_bug(rc, err, exc_name, message):
    assert rc == 1, err
    assert "Traceback (most recent call last)" in err, err
    assert f"{exc_name}: {message}" in err, err
    assert "mlg: error:" not in err, err


def _raising(exc):
    def boom(*args, **kwargs):
        raise exc
    return boom


# ----------------------------------------------------------------------------- (a), (c) bugs
@pytest.mark.parametrize("exc", [KeyError("theta_ov"), TypeError("unsupported operand"),
                                 ValueError("math domain error"), ZeroDivisionError("float division by zero"),
                                 OverflowError("math range error")], ids=lambda e: type(e).__name__)
def test_a_programming_error_inside_an_analysis_is_a_traceback_and_exit_1(exc, monkeypatch, capsys):
    # the driver reaches the analysis through the module (a deliberate bug where the work is done)
    monkeypatch.setattr(mlg_pin.analysis.trace, "trace", _raising(exc))
    rc, _, err = run_main(["trace", "--param", "F_u"], capsys)
    assert_bug(rc, err, type(exc).__name__, str(exc))
    assert "a bug in mlg-pin" in err.splitlines()[-1]


def test_a_value_error_deep_inside_is_not_shown_as_the_users_mistake(monkeypatch, capsys):
    # a ValueError from numpy or the standard library while rendering: a bug, whatever its text
    monkeypatch.setattr(mlg_pin.report.info, "model_summary", _raising(ValueError("could not broadcast")))
    rc, out, err = run_main(["info"], capsys)
    assert_bug(rc, err, "ValueError", "could not broadcast")
    assert "a bug in mlg-pin" in err.splitlines()[-1]


def test_an_mlg_error_raised_deep_inside_is_still_one_line(monkeypatch, capsys):
    # the same place, an error raised on purpose: the user's (one line naming it, exit 2)
    monkeypatch.setattr(mlg_pin.analysis.trace, "trace", _raising(errors.NoEquilibriumError("no lock here")))
    rc, _, err = run_main(["trace", "--param", "F_u"], capsys)
    assert_one_line_user_error(rc, err)
    assert err.strip() == "mlg: error: no lock here"


def test_continuations_own_errors_are_the_users_too(monkeypatch, capsys):
    monkeypatch.setattr(mlg_pin.analysis.trace, "trace",
                        _raising(continuation.ConvergenceError("Newton did not converge in 12 steps")))
    rc, _, err = run_main(["trace", "--param", "F_u"], capsys)
    assert_one_line_user_error(rc, err)
    assert "Newton did not converge in 12 steps" in err


# ----------------------------------------------------------------------------- (b) user errors
@pytest.mark.parametrize("argv,says", [
    (["check", "--set", "k=-5"], "'k' = -5 is below its minimum 0"),
    (["trace", "--param", "nope"], "unknown parameter 'nope'"),
    (["info", "--set", "k=6kN"], "'k' is in N/m, not N"),
    (["trace", "--param", "F_u", "--min", "5kN", "--max", "1kN"], "--min must be below --max"),
])
def test_a_bad_value_is_one_line_and_exit_2(argv, says, capsys):
    rc, _, err = run_main(argv, capsys)
    assert_one_line_user_error(rc, err)
    assert says in err


# ----------------------------------------------------------------------------- (d) the hierarchy
def _error_classes():
    return [obj for obj in vars(errors).values()
            if isinstance(obj, type) and issubclass(obj, BaseException) and obj.__module__ == errors.__name__]


def test_every_error_class_is_an_mlg_error_and_none_is_a_value_error_of_its_own():
    classes = _error_classes()
    assert errors.MlgError in classes and errors.CliError in classes and len(classes) > 10
    assert not issubclass(errors.MlgError, ValueError)
    for cls in classes:
        assert issubclass(cls, errors.MlgError), cls
        # the only ValueError in the tree is continuation's own (DomainError: a step outside a
        # parameter's range is rejected and shrunk), which the command line catches by its base
        via = [c for c in cls.__mro__ if ValueError in c.__bases__]
        assert all(c.__module__.startswith("continuation") for c in via), (cls, via)
        assert not issubclass(cls, ValueError) or issubclass(cls, continuation.ContinuationError), cls


def test_the_error_classes_the_other_modules_name_are_mlg_errors():
    from mlg_pin.app.check import CheckFailed
    from mlg_pin.units import UnitError
    from mlg_pin.viewer.live import ViewerError
    for cls in (cli.CliError, CheckFailed, UnitError, ViewerError):
        assert issubclass(cls, errors.MlgError) and not issubclass(cls, ValueError), cls


def test_one_line_folds_whitespace_and_names_a_silent_exception():
    assert errors.one_line(ValueError("a\n  b\tc ")) == "a b c"
    assert errors.one_line(KeyError()) == "KeyError"


# ----------------------------------------------------------------------------- the same, as a shell sees it
_BUGGY = textwrap.dedent("""
    import sys
    import mlg_pin.analysis.trace as t
    def boom(*args, **kwargs):
        raise KeyError("a deliberate bug")
    t.trace = boom
    from mlg_pin.entry import main
    sys.argv = ["mlg", "trace", "--param", "F_u"]
    sys.exit(main())
""")


def test_a_bug_seen_by_a_shell_exits_1_with_its_traceback():
    # the console script's own main (mlg_pin.entry.main), in a process of its own
    r = subprocess.run([sys.executable, "-c", _BUGGY], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert_bug(r.returncode, r.stderr, "KeyError", "'a deliberate bug'")


def test_a_bad_value_seen_by_a_shell_exits_2_in_one_line():
    r = subprocess.run(MLG + ["trace", "--param", "nope"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert_one_line_user_error(r.returncode, r.stderr)
    assert "unknown parameter 'nope'" in r.stderr
