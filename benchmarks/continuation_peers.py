"""Side-by-side benchmark of `continuation` against bice and contique.

Same problems, same counted residual / Jacobian callables, same stopping point
(the first fold of the branch), medians of repeated runs.  Per package and
setting we report residual evaluations, dF/dx evaluations, dF/dp evaluations,
wall time and the error of the fold parameter against an independent reference.
Each package runs twice: at its defaults and at its best settings (``BEST``,
chosen from the grid ``SWEEP`` by ``choose_best``; ``--sweep`` prints the grid).

* bice 0.4.6: pseudo-arclength stepper; folds detected by an eigenvalue sign
  change and, when ``always_locate_bifurcations`` is on (off by default), located by its
  built-in bisection.
  bice computes dF/dp by finite differences of the residual.
* contique 1.1.1: local-parametrisation continuation; it has no fold detection
  or location, so its fold estimate is the largest parameter value on the path
  (the step after which the parameter starts to decrease ends the run).

The peers are benchmark-only dependencies; the package never imports them.
Writes ``benchmarks/results_continuation.json`` and the table between the
``continuation-peers`` markers of ``docs/benchmarks.md``.

Run:  .venv/bin/python benchmarks/continuation_peers.py [--repeats 5] [--sweep]
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import continuation as cont  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _report  # noqa: E402

BEGIN = "<!-- BEGIN continuation-peers -->"
END = "<!-- END continuation-peers -->"


# --------------------------------------------------------------------------- problems
class Counted:
    """Residual F(x, p), Jacobian dF/dx and dF/dp with call counters."""

    def __init__(self, F, J, Jp):
        self._F, self._J, self._Jp = F, J, Jp
        self.reset()

    def reset(self):
        self.nF = self.nJ = self.nJp = 0

    def F(self, x, p):
        self.nF += 1
        return self._F(x, p)

    def J(self, x, p):
        self.nJ += 1
        return self._J(x, p)

    def Jp(self, x, p):
        self.nJp += 1
        return self._Jp(x, p)


def bratu(N=100):
    h = 1.0 / (N + 1)
    off = np.full(N - 1, 1.0 / h**2)

    def F(u, p):
        r = -2.0 * u
        r[1:] += u[:-1]
        r[:-1] += u[1:]
        return r / h**2 + p[0] * np.exp(u)

    def J(u, p):
        return np.diag(-2.0 / h**2 + p[0] * np.exp(u)) + np.diag(off, 1) + np.diag(off, -1)

    def Jp(u, p):
        return np.exp(u)[:, None]

    # Reference fold: Newton on the standard extended system F = 0, J v = 0, v.v0 = 1
    # with the analytic second derivatives (independent of the package under test).
    u = 1.18 * np.sin(np.pi * np.arange(1, N + 1) * h)
    lam = 3.5
    v = np.sin(np.pi * np.arange(1, N + 1) * h)
    v0 = v / np.linalg.norm(v)
    v = v0.copy()
    for _ in range(50):
        Jm = J(u, [lam])
        G = np.concatenate([F(u, [lam]), Jm @ v, [v0 @ v - 1]])
        A = np.zeros((2 * N + 1, 2 * N + 1))
        A[:N, :N], A[:N, 2 * N] = Jm, np.exp(u)
        A[N:2 * N, :N] = np.diag(lam * np.exp(u) * v)
        A[N:2 * N, N:2 * N] = Jm
        A[N:2 * N, 2 * N] = np.exp(u) * v
        A[2 * N, N:2 * N] = v0
        d = np.linalg.solve(A, -G)
        u, v, lam = u + d[:N], v + d[N:2 * N], lam + d[2 * N]
        if np.max(np.abs(d)) < 1e-15:
            break
    return dict(name=f"Bratu N={N}", F=F, J=J, Jp=Jp, x0=np.zeros(N), p0=np.array([0.0]), k=0, fold=float(lam))


def cusp():
    # x^3 - a x - b at a = 1, continued in b from x = -1.5: fold at b = 2 / (3 sqrt 3)
    F = lambda x, p: np.array([x[0] ** 3 - p[0] * x[0] - p[1]])
    J = lambda x, p: np.array([[3 * x[0] ** 2 - p[0]]])
    Jp = lambda x, p: np.array([[-x[0], -1.0]])
    return dict(name="cusp normal form x^3 - a x - b (fold in b, a = 1)", F=F, J=J, Jp=Jp,
                x0=np.array([-1.5]), p0=np.array([1.0, -1.875]), k=1, fold=2 / (3 * np.sqrt(3)))


# --------------------------------------------------------------------------- runners
# Each runner takes the problem, the counted callables and a dict of the package's own settings
# (empty: the package's defaults).  Settings a benchmark cannot do without - stop at the first fold,
# enough steps to get there - are not "settings" in that sense and are always set.

def run_ours(pb, c: Counted, settings):
    names = [f"p{i}" for i in range(len(pb["p0"]))]
    prob = cont.Problem(c.F, pb["x0"], dict(zip(names, pb["p0"])), jac_x=c.J, jac_p=c.Jp)
    opts = cont.ContinuationSettings(stop_at=("LP",), **settings)
    br = cont.continuation(prob, names[pb["k"]], opts)
    lps = br.points("LP")
    return (lps[0].p[names[pb["k"]]] if lps else None), dict(steps=br.n_steps)


def run_bice(pb, c: Counted, settings):
    from bice import Equation, Problem

    k = pb["k"]
    p_fixed = pb["p0"].copy()

    class Eq(Equation):
        def __init__(self):
            super().__init__()
            self.u = pb["x0"].copy()
            self.par = float(pb["p0"][k])

        def _p(self):
            p = p_fixed.copy()
            p[k] = self.par
            return p

        def rhs(self, u):
            return c.F(u, self._p())

        def jacobian(self, u):
            return c.J(u, self._p())

    class Prob(Problem):
        def __init__(self):
            super().__init__()
            self.eq_ = Eq()
            self.add_equation(self.eq_)
            self.continuation_parameter = (self.eq_, "par")

    prob = Prob()
    stp = prob.continuation_stepper
    for key in ("ds", "ds_max", "convergence_tolerance"):
        if key in settings:
            setattr(stp, key, settings[key])
    for key in ("always_locate_bifurcations", "use_sparse_matrices", "neigs"):
        if key in settings:
            setattr(prob.settings, key, settings[key])
    fold = None
    steps = 0
    with contextlib.redirect_stdout(io.StringIO()):
        for steps in range(1, 2001):
            prob.continuation_step()
            sol = prob.bifurcation_diagram.active_branch.solutions[-1]
            # bice flags the first point past the fold (or, with location on, the located point)
            if sol.is_bifurcation():
                fold = sol.p
                break
    return fold, dict(steps=steps)


def run_contique(pb, c: Counted, settings):
    import contique

    k = pb["k"]
    p_fixed = pb["p0"].copy()

    def pv(lpf):
        p = p_fixed.copy()
        p[k] = lpf
        return p

    fun = lambda x, lpf, *_: c.F(x, pv(lpf))
    dfdx = lambda x, lpf, *_: c.J(x, pv(lpf))
    dfdl = lambda x, lpf, *_: c.Jp(x, pv(lpf))[:, k]
    n = pb["x0"].size
    best, prev, steps = -np.inf, -np.inf, 0
    kw = dict(maxsteps=2000)          # enough steps to reach the fold; the run stops there
    kw.update(settings)
    with contextlib.redirect_stdout(io.StringIO()):
        gen = contique.solve(fun=fun, x0=pb["x0"].copy(), lpf0=float(pb["p0"][k]), jac=(dfdx, dfdl), **kw)
        for res in gen:
            lpf = res.x[n]
            steps += 1
            if lpf < prev:  # first decrease: the fold was passed on the previous step
                break
            prev = lpf
            best = max(best, lpf)
    return (best if steps > 1 and lpf < prev else None), dict(steps=steps - 1)


RUNNERS = {"continuation (this package)": run_ours, "bice 0.4.6": run_bice, "contique 1.1.1": run_contique}

# Settings of each row.  "defaults" is the package as installed.  "best" is, per problem, what
# `choose_best` picks from the grid in ``SWEEP``; ``--sweep`` prints the whole grid and the choice,
# so it can be checked and redone (evaluation counts are deterministic, times are not used).
BEST = {
    "continuation (this package)": {"Bratu": dict(ds=0.5, ds_max=2.0), "cusp": dict(ds=0.5, ds_max=1.0)},
    "bice 0.4.6": {"Bratu": dict(ds=1.0, always_locate_bifurcations=True, convergence_tolerance=1e-8,
                                 use_sparse_matrices=False),
                   "cusp": dict(ds=1.0, always_locate_bifurcations=True, convergence_tolerance=1e-8,
                                use_sparse_matrices=False)},
    "contique 1.1.1": {"Bratu": dict(dxmax=0.01, dlpfmax=0.01, maxiter=20, tol=1e-10),
                       "cusp": dict(dxmax=0.002, dlpfmax=0.002, maxiter=20, tol=1e-10)},
}

SWEEP = {
    "continuation (this package)": [dict(ds=ds, ds_max=dm) for ds, dm in
                                    ((0.01, 0.1), (0.1, 0.5), (0.2, 0.5), (0.5, 1.0), (0.5, 2.0), (1.0, 4.0))],
    "bice 0.4.6": [dict(ds=ds, always_locate_bifurcations=True, convergence_tolerance=tol, use_sparse_matrices=False)
                   for tol in (1e-8, 1e-10) for ds in (0.1, 0.3, 0.5, 1.0, 2.0)],
    "contique 1.1.1": [dict(dxmax=d, dlpfmax=d, maxiter=20, tol=1e-10) for d in (0.5, 0.2, 0.1, 0.05, 0.01, 0.002)],
}


def choose_best(results):
    """The cheapest (residual + Jacobian evaluations) of ``[(settings, result)]`` with fold error
    <= 1e-8; if none, the cheapest within a factor 2 of the smallest error."""
    found = [(st, r) for st, r in results if r["fold_error"] is not None]
    if not found:
        return None
    ok = [(st, r) for st, r in found if r["fold_error"] <= 1e-8]
    if not ok:
        emin = min(r["fold_error"] for _, r in found)
        ok = [(st, r) for st, r in found if r["fold_error"] <= 2 * emin]
    return min(ok, key=lambda sr: sr[1]["residual_evals"] + sr[1]["jacobian_evals"] + sr[1]["dfdp_evals"])[0]


def settings_for(pkg, variant, pb):
    if variant == "defaults":
        return {}
    return BEST[pkg]["Bratu" if pb["name"].startswith("Bratu") else "cusp"]


def describe(settings):
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in settings.items()) or "defaults"


def bench(pb, runner, settings, repeats):
    c = Counted(pb["F"], pb["J"], pb["Jp"])
    rows = []
    runner(pb, c, settings)  # warm-up (imports, caches), not timed
    for _ in range(repeats):
        c.reset()
        t0 = time.perf_counter()
        fold, info = runner(pb, c, settings)
        dt = time.perf_counter() - t0
        rows.append(dict(time=dt, nF=c.nF, nJ=c.nJ, nJp=c.nJp, fold=fold, **info))
    med = lambda key: statistics.median(r[key] for r in rows)
    fold = None if rows[0]["fold"] is None else float(rows[0]["fold"])
    return dict(settings=dict(settings), time_s=med("time"), residual_evals=med("nF"), jacobian_evals=med("nJ"),
                dfdp_evals=med("nJp"), steps=med("steps"), fold=fold,
                fold_error=None if fold is None else abs(fold - pb["fold"]), runs=len(rows))


def sweep(repeats=1):
    """Print every setting of ``SWEEP`` on every problem and the one `choose_best` picks."""
    for pb in (bratu(100), cusp()):
        for pkg, grid in SWEEP.items():
            results = []
            for st in grid:
                r = bench(pb, RUNNERS[pkg], st, repeats)
                results.append((st, r))
                err = "not found" if r["fold_error"] is None else f"{r['fold_error']:.2e}"
                print(f"{pb['name'][:12]:<12} {pkg:<28} {describe(st):<75} F={r['residual_evals']:<6g} "
                      f"J={r['jacobian_evals']:<5g} Jp={r['dfdp_evals']:<5g} t={1e3 * r['time_s']:8.2f} ms err={err}")
            print(f"  best for {pb['name'][:12]}, {pkg}: {describe(choose_best(results) or {})}")


# --------------------------------------------------------------------------- output
def machine_info():
    return _report.machine_info(("numpy", "scipy", "bice", "contique"))


def atomic_write(path: Path, text: str):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp_", suffix=path.name)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def markdown(results, info, repeats):
    lines = [
        "## Continuation: fold location against bice and contique",
        "",
        f"Generated by `benchmarks/continuation_peers.py` (median of {repeats} runs each; same counted "
        "callables; every package stops at its first fold).  Fold error is against an independent "
        "reference (analytic for the cusp normal form; Newton on the standard extended system with "
        "analytic second derivatives for Bratu).",
        "",
        f"Machine: {info['platform']}, CPU: {info['cpu']} ({info['cores']} cores), Python {info['python']}, "
        + ", ".join(f"{k} {v}" for k, v in info["packages"].items()) + f"; run {info['date']}.",
        "",
    ]
    for res in results:
        lines += [f"**{res['problem']}** (reference fold parameter {res['reference_fold']:.15g})", "",
                  "| package | settings | residual evals | dF/dx evals | dF/dp evals | steps | wall time [ms] "
                  "| fold error |",
                  "|---|---|---:|---:|---:|---:|---:|---:|"]
        for row in res["rows"]:
            r = row["result"]
            err = "not found" if r["fold_error"] is None else f"{r['fold_error']:.2e}"
            st = "defaults" if row["variant"] == "defaults" else f"best: `{describe(r['settings'])}`"
            lines.append(f"| {row['package']} | {st} | "
                         f"{r['residual_evals']:g} | {r['jacobian_evals']:g} | {r['dfdp_evals']:g} | "
                         f"{r['steps']:g} | {1e3 * r['time_s']:.2f} | {err} |")
        lines.append("")
    lines += [
        "Settings: *defaults* is each package as installed (bice: ds = 1e-3, Newton tolerance 1e-8, "
        "sparse solves, fold detected from the eigenvalues but not located; contique: dxmax = dlpfmax "
        "= 0.05, tol = 1e-6; this package: `ContinuationSettings()`), only the stop at the first fold "
        "and enough steps to reach it being set.  *best* is, per problem, the cheapest setting (residual "
        "+ Jacobian evaluations) of a small grid (`SWEEP` in the script, printed with the choice by "
        "`--sweep`) whose fold error is at most 1e-8; contique reaches that on none, so its best is "
        "the cheapest within a factor 2 of its smallest error.",
        "",
        "Notes: bice locates folds (when `always_locate_bifurcations` is on) by bisection on the "
        "eigenvalue closest to zero, to its default tolerance; without it, its fold is the first "
        "point flagged past the fold.  It differentiates in the parameter by finite differences of "
        "the residual (counted as residual evaluations), and its eigenvalue solve per step is part of "
        "its time.  contique has no fold detection or location: its value is the largest parameter "
        "reached on its path, so its error is set by its step near the fold.  This package locates "
        "the fold by Newton on the minimally augmented system.",
    ]
    return "\n".join(lines)


def write_docs(md: str):
    path = ROOT / "docs" / "benchmarks.md"
    path.parent.mkdir(exist_ok=True)
    text = path.read_text() if path.exists() else f"# Benchmarks\n\n{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        text = text.rstrip("\n") + f"\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    atomic_write(path, f"{head}{BEGIN}\n{md}\n{END}{tail}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sweep", action="store_true", help="print the settings grid instead (to choose BEST)")
    args = ap.parse_args(argv)
    if args.sweep:
        sweep()
        return
    info = machine_info()
    results = []
    for pb in (bratu(100), cusp()):
        res = dict(problem=pb["name"], reference_fold=pb["fold"], rows=[])
        for pkg, runner in RUNNERS.items():
            for variant in ("defaults", "best"):
                r = bench(pb, runner, settings_for(pkg, variant, pb), args.repeats)
                res["rows"].append(dict(package=pkg, variant=variant, result=r))
                print(f"{pb['name'][:12]:<12} {pkg:<28} {variant:<8} F={r['residual_evals']:<6g} "
                      f"J={r['jacobian_evals']:<5g} Jp={r['dfdp_evals']:<5g} t={1e3 * r['time_s']:8.2f} ms  "
                      f"err={r['fold_error']}")
        results.append(res)
    out = dict(machine=info, repeats=args.repeats, results=results)
    atomic_write(ROOT / "benchmarks" / "results_continuation.json", json.dumps(out, indent=1))
    write_docs(markdown(results, info, args.repeats))


if __name__ == "__main__":
    main()
