"""Shared plumbing of the benchmark scripts: machine info, medians, atomic writes, and the
marked sections of docs/benchmarks.md that each script refreshes."""
from __future__ import annotations

import json
import os
import platform
import statistics
import time
from importlib import metadata

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(ROOT, "docs", "benchmarks.md")


def machine_info(packages=("pin", "numpy", "scipy", "meshcat")) -> dict:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = {}
    for pkg in packages:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    return dict(platform=platform.platform(), cpu=cpu, cores=os.cpu_count(),
                python=platform.python_version(), packages=versions,
                date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))


def median_time(fn, repeats: int = 15, number: int = 200) -> float:
    """Median over ``repeats`` of the mean time of ``number`` calls, seconds per call."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t) / number)
    return statistics.median(times)


def atomic_write(path: str, text: str) -> None:
    from mlg_pin.files import write_text
    write_text(path, text)


def update_json(path: str, key: str, value) -> None:
    """Set results[key] = value in a JSON file shared by several benchmarks."""
    data = {}
    if os.path.exists(path):
        with open(path) as f:
            data = json.load(f)
    data[key] = value
    data.setdefault("machine", machine_info())
    atomic_write(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def update_doc_section(name: str, markdown: str, doc: str = DOC) -> None:
    """Replace the text between <!-- BEGIN name --> and <!-- END name --> (appended if absent)."""
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    text = open(doc).read() if os.path.exists(doc) else "# Benchmarks\n"
    block = f"{begin}\n{markdown.rstrip()}\n{end}"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = head + block + tail
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    atomic_write(doc, text)


def machine_line(info: dict) -> str:
    pk = ", ".join(f"{k} {v}" for k, v in info["packages"].items())
    return f"Machine: {info['cpu']}, {info['cores']} cores, Python {info['python']}, {pk}; run {info['date']}."


# ----------------------------------------------------------------------------- before / after
def before_after_arguments(ap) -> None:
    """The options every before/after benchmark takes: --label, --save, --baseline, --no-doc."""
    ap.add_argument("--label", default="now")
    ap.add_argument("--save", help="write the figures to this JSON")
    ap.add_argument("--baseline", help="a JSON saved with --save from the checkout before the change")
    ap.add_argument("--no-doc", action="store_true", help="do not refresh docs/benchmarks.md")


def save_and_baseline(a, now: dict, key: str | None = None):
    """Write ``now`` to ``--save`` (if given); return the figures of the checkout before the change:
    ``--baseline``'s, else (with ``key``) those an earlier run stored in results.json[key]["before"]."""
    if a.save:
        atomic_write(a.save, json.dumps(now, indent=2) + "\n")
    if a.baseline:
        with open(a.baseline) as f:
            return json.load(f)
    if key is None:
        return None
    try:                                     # the baseline stored by an earlier run with --baseline
        with open(os.path.join(ROOT, "benchmarks", "results.json")) as f:
            return json.load(f).get(key, {}).get("before")
    except (OSError, ValueError):
        return None


def before_sentence(before) -> str:
    """The sentence that says where a section's "before" column comes from ("" without one)."""
    if not before:
        return ""
    return f" Before: the checkout at `{before.get('label')}`, measured {before['machine']['date']} on this machine."


def publish(a, key: str, section: str, text: str, now: dict, before) -> None:
    """Print the section; unless --no-doc, refresh it in docs/benchmarks.md and results.json[key]."""
    print(text)
    if not a.no_doc:
        update_json(os.path.join(ROOT, "benchmarks", "results.json"), key, dict(now=now, before=before))
        update_doc_section(section, text)
