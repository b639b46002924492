"""Whole jobs as a user runs them: each command a fresh process, timed from start to exit.

Cases (the `jaxspread` console script of this checkout's environment):
- `demo cold` / `demo warm`: `jaxspread demo` with an empty compilation cache, then again
  with the cache the first run filled;
- `simulate cold` / `simulate warm`: `jaxspread simulate --model protrusive --t-end 200`, the same;
- `fit 10 cells`: `jaxspread fit` of s0, t0 and σ_prot,max with search and intervals, on 10
  synthetic cells of the discrete model (two densities, 100 and 1000 µm⁻², five cells each,
  made by `jaxspread.inference.example.make_example` with seed 7 before the timing; the demo's resolution
  and search: `--n-free 12 --starts 8 --polish 2`), cold cache.

For each case: the wall time of the process, its exit status, the compile and run seconds it
reports (`compile_s`, `run_s` of its fit.json or summary.json), and the load average before
and after. Time it on a quiet machine (nothing else running: no test suite, no other
benchmark); a case whose load average before it was ≥ 1 is marked as taken under load.

The figures are compared with a baseline file (`benchmarks/baseline_jobs.json`, written by
`--update-baseline`): a wall, compile or run time more than 30 % above its baseline is flagged,
so that a slower JAX release or a slower change is seen.

Usage::

    python benchmarks/jobs.py [--cases demo simulate fit10] [--cold-only] [--json PATH]
        [--update-baseline] [--quick]

`--quick` (smoke test): `simulate` to 5 s and a 2-cell fit at 8 elements with 2 starts and no
intervals; not comparable with the baseline, which it never writes.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
BASELINE = HERE / "baseline_jobs.json"
SLOWER = 1.3  # flagged beyond this ratio to the baseline
CASES = ("demo", "simulate", "fit10")
TIMES = ("wall_s", "compile_s", "run_s")


def _jaxspread():
    """The console script beside this interpreter (the project's venv), else `python -m jaxspread`."""
    script = pathlib.Path(sys.executable).with_name("jaxspread")
    return [str(script)] if script.exists() else [sys.executable, "-m", "jaxspread"]


def _reported(out):
    """compile_s and run_s from the job's fit.json or summary.json (None where absent)."""
    for name in ("fit.json", "summary.json"):
        path = pathlib.Path(out) / name
        if path.is_file():
            d = json.loads(path.read_text())
            return {"compile_s": d.get("compile_s"), "run_s": d.get("run_s")}
    return {"compile_s": None, "run_s": None}


def run_job(name, args, cache, out, log):
    """Run `jaxspread ARGS --out OUT` with the compilation cache in `cache`; its timing row."""
    env = dict(os.environ, JAXSPREAD_CACHE_DIR=str(cache))
    command = _jaxspread() + list(args) + ["--out", str(out)]
    before = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.perf_counter() - t0
    row = {"case": name, "command": "jaxspread " + " ".join(args), "wall_s": round(wall, 1), "rc": proc.returncode,
           **_reported(out), "load_before": round(before, 2), "load_after": round(os.getloadavg()[0], 2)}
    row["under_load"] = before >= 1.0
    log(f"{name}: {wall:.1f} s, exit {proc.returncode}, load {before:.2f} -> {row['load_after']:.2f}")
    if proc.returncode not in (0, 3):  # 3: a fit that stalled still ran to its end
        log(proc.stdout[-2000:])
    return row


def _synthetic(path, quick):
    """Write the 10-cell synthetic data set (2 cells in --quick) to `path`."""
    from jaxspread.inference.data import write_curves
    from jaxspread.inference.example import make_example

    import jax

    jax.config.update("jax_enable_x64", True)
    curves = make_example(seed=7, densities=(100.0, 1000.0), cells=1 if quick else 5, progress=False)
    write_curves(path, curves)


def run(cases, quick, log=print, cold_only=False):
    rows = []
    labels = ("cold",) if cold_only else ("cold", "warm")
    with tempfile.TemporaryDirectory(prefix="jaxspread-jobs-") as tmp:
        tmp = pathlib.Path(tmp)
        if "demo" in cases and not quick:
            cache = tmp / "cache-demo"
            for label in labels:
                rows.append(run_job(f"demo {label}", ["demo"], cache, tmp / f"demo-{label}", log))
        if "simulate" in cases:
            cache, t_end = tmp / "cache-simulate", "5" if quick else "200"
            for label in labels:
                args = ["simulate", "--model", "protrusive", "--t-end", t_end]
                rows.append(run_job(f"simulate {label}", args, cache, tmp / f"simulate-{label}", log))
        if "fit10" in cases:
            data = tmp / "cells.csv"
            _synthetic(data, quick)
            args = ["fit", str(data), "--model", "discrete", "--free", "s0,t0,sigma_prot_max"]
            args += ["--n-free", "8", "--starts", "2", "--polish", "1", "--no-intervals"] if quick else \
                ["--n-free", "12", "--starts", "8", "--polish", "2"]
            rows.append(run_job("fit 2 cells (quick)" if quick else "fit 10 cells", args, tmp / "cache-fit",
                                tmp / "fit", log))
    return rows


def compare(rows, baseline):
    """Each row with `slower`: the times more than `SLOWER` × their baseline figure."""
    for row in rows:
        base = baseline.get(row["case"], {})
        row["slower"] = [k for k in TIMES if row.get(k) is not None and base.get(k)
                         and row[k] > SLOWER * base[k]]
    return rows


def table(rows, baseline):
    lines = ["| case | wall (s) | compile (s) | run (s) | exit | load before → after | baseline wall (s) | flag |",
             "|---|---:|---:|---:|---:|---|---:|---|"]
    for r in rows:
        def fmt(v):
            return "—" if v is None else f"{v:.1f}"

        base = baseline.get(r["case"], {}).get("wall_s")
        flag = ("> 1.3× baseline: " + ", ".join(r["slower"])) if r.get("slower") else ""
        flag += " (under load)" if r["under_load"] else ""
        lines.append(f"| {r['case']} | {r['wall_s']:.1f} | {fmt(r['compile_s'])} | {fmt(r['run_s'])} | {r['rc']} | "
                     f"{r['load_before']:.2f} → {r['load_after']:.2f} | {fmt(base)} | {flag} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    p.add_argument("--json", help="also write the rows as JSON to this path")
    p.add_argument("--quick", action="store_true", help="smoke test (see the module docstring)")
    p.add_argument("--cold-only", action="store_true",
                   help="demo and simulate with a cold cache only (a demo run takes tens of minutes)")
    p.add_argument("--update-baseline", action="store_true", help=f"write the figures to {BASELINE.name}")
    args = p.parse_args(argv)
    baseline = json.loads(BASELINE.read_text()) if BASELINE.is_file() and not args.quick else {}
    rows = compare(run(args.cases, args.quick, cold_only=args.cold_only), baseline)
    print(table(rows, baseline))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    if args.update_baseline and not args.quick:
        merged = {**baseline, **{r["case"]: {k: r[k] for k in TIMES} for r in rows if not r["under_load"]}}
        BASELINE.write_text(json.dumps(merged, indent=2) + "\n")
        print(f"wrote {BASELINE}")
    return 0 if all(r["rc"] in (0, 3) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
