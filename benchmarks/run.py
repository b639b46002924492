"""Every performance benchmark in one run: a JSON file and a table.

Sections (float64, default `Config()` unless said otherwise; every ratio is measured in this
run, on this machine):

1. `forward`: per model, compile time (`jit(...).lower(...).compile()`) and wall time of the
   compiled call (median of `--repeats`) of a `--t-end` trajectory (default 200 s, saved every
   second; the Brownian zipper twice as long, as in the paper): protrusive, discrete
   (ρ_l = 1000 µm⁻²), protrusive-adhesion, each with µ = 1660 Pa·s, and brownian at
   ρ_l = 1000 µm⁻² with its µ = 200 Pa·s; then the protrusive zipper with the explicit step at
   the previous default (48 + 24 elements, grading 1.2), the baseline of the semi-implicit one.
2. `gradients`: discrete model, loss = mean contact area over the save times of a
   `--grad-t-end` trajectory, as a function of x = (s0, t0, σ_prot,max); the wall time of the
   loss itself (forward), of `jax.jacfwd` and of `jax.grad`, and their ratios to the forward.
3. `memory`: `compile().memory_analysis()` (temp + argument + output bytes) of the forward and
   of the reverse-mode gradient of section 2, with the step under `jax.checkpoint` (as the
   simulator has it) and without. Memory scales with the scan length `max_steps`, not t_end.
4. `batch`: `jax.vmap` over 1, 4, 16, 64 discrete trajectories of `--batch-t-end` seconds
   (site_shift spread over [0, 1)). Under `vmap` the step's `lax.cond` becomes a select, so every
   member pays all `max_steps` steps: the budget is set to 1.3× the steps one trajectory needs
   (measured first, plain jit), and a member that runs out would show status 3.
5. `jobs` (only with `--sections jobs`): whole processes as a user runs them, cold and warm
   compilation cache, compared with `benchmarks/baseline_jobs.json` (`benchmarks/jobs.py`).

Targets (2-core CPU): 200 s protrusive trajectory ≤ 1.0 s after compile, discrete and
protrusive-adhesion ≤ 1.5 s, Brownian zipper over 400 s ≤ 3 s; compile ≤ 15 s; 16-trajectory vmap
≤ 10× one trajectory; gradient for 3 parameters ≤ 3× forward (the better of jacfwd and grad).

Usage::

    python benchmarks/run.py [--out benchmarks/results.json] [--quick] [--repeats 1]
        [--t-end 200] [--grad-t-end 200] [--batch-t-end 20] [--batch-sizes 1 4 16 64]
        [--models ...] [--sections forward gradients memory batch]

`--quick` (smoke test, a few minutes): 8 + 4 elements, t_end 10 s, gradients at 5 s, batches of 1
and 4 at 2 s; written to ./results-quick.json unless `--out` is given.
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

MODELS = ("protrusive", "discrete", "protrusive-adhesion", "brownian")
SECTIONS = ("forward", "gradients", "memory", "batch", "jobs")
DEFAULT_SECTIONS = SECTIONS[:4]  # `jobs` (whole processes, tens of minutes) only when asked for
TARGETS = {"run_s": {"protrusive": 1.0, "discrete": 1.5, "protrusive-adhesion": 1.5, "brownian": 3.0},
           "compile_s": 15.0, "batch16_over_one": 10.0, "gradient_over_forward": 3.0}
GRAD_FIELDS = ("s0", "t0", "sigma_prot_max")


def _params(name):
    import jaxspread

    model = jaxspread.get_model(name)
    return model, jaxspread.validate(jaxspread.Params(mu=model.viscosity, rho_l=1000.0))


def _save_times(t_end):
    return jnp.asarray(np.linspace(0.0, t_end, int(round(t_end)) + 1 if t_end >= 2 else 3))


def _compile_and_time(fn, args, repeats):
    """(compiled, compile_s, median wall s, output) of `jax.jit(fn)` on `args`."""
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(*args))
        walls.append(time.perf_counter() - t0)
    return compiled, compile_s, statistics.median(walls), out


def _memory(compiled):
    """Temp, argument and output bytes of a compiled function, and their sum (MiB)."""
    m = compiled.memory_analysis()
    if m is None:
        return None
    parts = {k: int(getattr(m, f"{k}_size_in_bytes", 0)) for k in ("temp", "argument", "output")}
    parts["total_mib"] = round(sum(parts.values()) / 2**20, 2)
    return parts


def forward(models, t_end, repeats, log, elements):
    import jaxspread

    old_default = jaxspread.Config(**{"n_free": 48, "n_disk": 24, **elements}, stretch=1.2, step=jaxspread.Explicit())
    cases = [(name, name, jaxspread.Config(**elements)) for name in models]
    baseline = f"protrusive (explicit, {old_default.n_free} + {old_default.n_disk}, stretch 1.2)"
    if "protrusive" in models:
        cases.append((baseline, "protrusive", old_default))
    rows = []
    for label, name, config in cases:
        t = 2 * t_end if name == "brownian" else t_end
        log(f"forward: {label}, {t:g} s (compile + {repeats} run(s))")
        model, params = _params(name)
        run = jaxspread.make_simulator(model, config, t)
        _, c, wall, traj = _compile_and_time(run, (params, _save_times(t)), repeats)
        steps = int(traj.steps)
        rows.append({
            "model": label, "baseline": label == baseline, "t_end_s": t, "mu": float(params.mu), "rho_l": float(params.rho_l),
            "compile_s": round(c, 2), "run_s": round(wall, 2), "steps": steps,
            "ms_per_step": round(1e3 * wall / max(steps, 1), 2), "status": traj.message(),
            "final_contact_area_um2": round(float(traj.contact_area[-1]), 2),
        })
    return rows


def _loss_fn(config, t_end):
    """loss(x) = mean contact area (µm²) of a discrete trajectory with (s0, t0, σ_prot,max) = x."""
    import jaxspread

    model, params = _params("discrete")
    t_save = _save_times(t_end)

    def loss(x):
        p = params.replace(**{k: x[i] for i, k in enumerate(GRAD_FIELDS)})
        return jnp.mean(jaxspread.make_simulator(model, config, t_end)(p, t_save).contact_area)

    x0 = jnp.asarray([float(getattr(params, k)) for k in GRAD_FIELDS])
    return loss, x0


def gradients(t_end, repeats, log, elements):
    import jaxspread

    loss, x0 = _loss_fn(jaxspread.Config(**elements), t_end)
    out = {"t_end_s": t_end, "parameters": list(GRAD_FIELDS), "loss": "mean contact area (µm²)"}
    compiled = {}
    for mode, fn in (("forward", loss), ("jacfwd", jax.jacfwd(loss)), ("grad", jax.grad(loss))):
        log(f"gradients: {mode} ({t_end:g} s discrete, compile + {repeats} run(s))")
        compiled[mode], c, wall, value = _compile_and_time(fn, (x0,), repeats)
        out[mode] = {"compile_s": round(c, 2), "run_s": round(wall, 3),
                     "value": np.asarray(value).tolist()}
    for mode in ("jacfwd", "grad"):
        out[mode]["over_forward"] = round(out[mode]["run_s"] / out["forward"]["run_s"], 2)
    return out, compiled, (loss, x0)


def memory(t_end, compiled, log, elements):
    import jaxspread

    if compiled is None:  # gradients section skipped: compile what is needed here
        loss, x0 = _loss_fn(jaxspread.Config(**elements), t_end)
        log("memory: compiling forward and grad (checkpointed)")
        compiled = {"forward": jax.jit(loss).lower(x0).compile(),
                    "grad": jax.jit(jax.grad(loss)).lower(x0).compile()}
    out = {"t_end_s": t_end, "max_steps": jaxspread.Config(**elements).budget(t_end),
           "forward": _memory(compiled["forward"]),
           "grad_checkpointed": _memory(compiled["grad"])}
    log("memory: compiling grad without jax.checkpoint (memory analysis only, not run)")
    loss, x0 = _loss_fn(jaxspread.Config(**elements, checkpoint=False), t_end)
    out["grad_no_checkpoint"] = _memory(jax.jit(jax.grad(loss)).lower(x0).compile())
    return out


def batch(batch_sizes, t_end, repeats, log, elements):
    import jaxspread

    model, params = _params("discrete")
    t_save = _save_times(t_end)
    log(f"batch: one discrete trajectory of {t_end:g} s (plain jit) to size the step budget")
    _, c1, one_s, traj = _compile_and_time(jaxspread.make_simulator(model, jaxspread.Config(**elements), t_end),
                                           (params, t_save), repeats)
    budget = int(math.ceil(1.3 * int(traj.steps)))
    config = jaxspread.Config(**elements, max_steps=budget)
    rows = []
    for n in batch_sizes:
        log(f"batch: vmap over {n} trajectories, max_steps = {budget}")
        pb = jaxspread.broadcast_params(params, site_shift=np.arange(n) / n)
        run = jaxspread.make_simulator(model, config)  # vmaps over pb's 1-D site_shift
        _, c, wall, out = _compile_and_time(run, (pb, t_save), repeats)
        status = np.asarray(out.status)
        rows.append({"n": n, "compile_s": round(c, 2), "run_s": round(wall, 3),
                     "per_trajectory_s": round(wall / n, 4), "steps_max": int(np.max(out.steps)),
                     "status_nonzero": int(np.count_nonzero(status))})
    base = next((r["run_s"] for r in rows if r["n"] == 1), None)
    for r in rows:
        r["over_one_plain"] = round(r["run_s"] / one_s, 2)
        r["over_vmap1"] = round(r["run_s"] / base, 2) if base else None
    return {"t_end_s": t_end, "model": "discrete", "varied": "site_shift = k/n", "max_steps": budget,
            "one_trajectory": {"compile_s": round(c1, 2), "run_s": round(one_s, 3),
                               "steps": int(traj.steps)},
            "rows": rows}


def _verdict(value, target):
    return "met" if value is not None and value <= target else "not met"


def _heading(title, columns):
    """Markdown lines of a table heading (an optional title line and blank line first)."""
    rule = "|" + "|".join("---" if i == 0 or "status" in c or "target" in c else "---:"
                          for i, c in enumerate(columns)) + "|"
    return ([title, ""] if title else []) + ["| " + " | ".join(columns) + " |", rule]


def table(res):
    """The printed summary (markdown)."""
    lines = []
    if "forward" in res:
        lines += _heading(None, ("model", "t_end (s)", "compile (s)", "run (s)", "steps", "ms/step", "status",
                                 f"target run, compile ≤ {TARGETS['compile_s']:g} s"))
        for r in res["forward"]:
            target = TARGETS["run_s"].get(r["model"])
            verdict = "baseline" if target is None else (
                f"run ≤ {target:g} s {_verdict(r['run_s'], target)}, compile "
                f"{_verdict(r['compile_s'], TARGETS['compile_s'])}")
            lines.append(f"| {r['model']} | {r['t_end_s']:g} | {r['compile_s']:.1f} | {r['run_s']:.2f} | "
                         f"{r['steps']} | {r['ms_per_step']:.2f} | {r['status']} | {verdict} |")
        base = next((r for r in res["forward"] if r.get("baseline")), None)
        new = next((r for r in res["forward"] if r["model"] == "protrusive"), None)
        if base and new:
            lines.append(f"\nprotrusive, {new['t_end_s']:g} s: semi-implicit default {new['run_s']:.2f} s vs explicit at the old "
                         f"default {base['run_s']:.2f} s ({base['run_s'] / new['run_s']:.1f}× faster, same run)")
        lines.append("")
    if "gradients" in res:
        g = res["gradients"]
        lines += _heading(f"Gradients (discrete, {g['t_end_s']:g} s, x = {', '.join(g['parameters'])}; "
                          "target: the better of jacfwd and grad ≤ 3× forward):", ("mode", "compile (s)", "run (s)", "× forward", "target"))
        for mode in ("forward", "jacfwd", "grad"):
            r = g[mode]
            ratio = r.get("over_forward")
            lines.append(f"| {mode} | {r['compile_s']:.1f} | {r['run_s']:.3f} | "
                         f"{'1' if ratio is None else f'{ratio:.2f}'} | "
                         f"{'' if ratio is None else _verdict(ratio, TARGETS['gradient_over_forward'])} |")
        lines.append("")
    if "memory" in res:
        m = res["memory"]
        lines += _heading(f"Memory (compile().memory_analysis(), max_steps = {m['max_steps']}, "
                          f"{m['t_end_s']:g} s discrete):",
                          ("function", "temp (MiB)", "argument (MiB)", "output (MiB)", "total (MiB)"))
        for key in ("forward", "grad_checkpointed", "grad_no_checkpoint"):
            r = m.get(key)
            if r:
                lines.append(f"| {key} | {r['temp'] / 2**20:.2f} | {r['argument'] / 2**20:.3f} | "
                             f"{r['output'] / 2**20:.3f} | {r['total_mib']:.2f} |")
        lines.append("")
    if "batch" in res:
        b = res["batch"]
        o = b["one_trajectory"]
        lines += [f"Batch (vmap, discrete, {b['t_end_s']:g} s, {b['varied']}, max_steps = {b['max_steps']} = 1.3× "
                  f"the {o['steps']} steps of one trajectory; one trajectory, plain jit: {o['run_s']:.3f} s):", "",
                  ] + _heading(None, ("n", "compile (s)", "run (s)", "per trajectory (s)", "× one (plain)",
                                      "× vmap n=1", "not ok"))
        for r in b["rows"]:
            lines.append(f"| {r['n']} | {r['compile_s']:.1f} | {r['run_s']:.3f} | {r['per_trajectory_s']:.4f} | "
                         f"{r['over_one_plain']:.2f} | {r['over_vmap1']} | {r['status_nonzero']} |")
        r16 = next((r for r in b["rows"] if r["n"] == 16), None)
        if r16:
            lines.append(f"\n16-trajectory batch: {r16['over_one_plain']:.2f}× one plain trajectory "
                         f"(target ≤ {TARGETS['batch16_over_one']:g}×: "
                         f"{_verdict(r16['over_one_plain'], TARGETS['batch16_over_one'])})")
    return "\n".join(lines)


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", help="JSON output path (default: benchmarks/results.json; --quick: "
                   "./results-quick.json)")
    p.add_argument("--quick", action="store_true", help="short smoke run (see module docstring)")
    p.add_argument("--repeats", type=int, default=1, help="timed calls per measurement (median)")
    p.add_argument("--t-end", type=float, help="forward trajectories (s); 200, quick 10")
    p.add_argument("--grad-t-end", type=float, help="gradient trajectories (s); 200, quick 5")
    p.add_argument("--batch-t-end", type=float, help="batch trajectories (s); 20, quick 2")
    p.add_argument("--batch-sizes", type=int, nargs="+", help="batch sizes; 1 4 16 64, quick 1 4")
    p.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS))
    p.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(DEFAULT_SECTIONS),
                   help="default: %(default)s; jobs: whole processes (benchmarks/jobs.py)")
    args = p.parse_args(argv)
    quick = args.quick
    if args.out is None:
        args.out = ("results-quick.json" if quick else
                    os.path.join(os.path.dirname(os.path.abspath(__file__)), "results.json"))
    t_end = args.t_end or (10.0 if quick else 200.0)
    grad_t_end = args.grad_t_end or (5.0 if quick else 200.0)
    batch_t_end = args.batch_t_end or (2.0 if quick else 20.0)
    sizes = args.batch_sizes or ([1, 4] if quick else [1, 4, 16, 64])
    if args.repeats < 1 or min(t_end, grad_t_end, batch_t_end) <= 0 or min(sizes) < 1:
        p.error("--repeats, times and batch sizes must be positive")

    from stokes_step import machine

    start = time.perf_counter()

    def log(text):
        print(f"[{time.perf_counter() - start:7.1f} s] {text}", file=sys.stderr, flush=True)

    info = machine()
    info["devices"] = [str(d) for d in jax.devices()]
    res = {"machine": info, "quick": quick, "targets": TARGETS,
           "command": " ".join(["python benchmarks/run.py"] + (argv if argv is not None else sys.argv[1:]))}
    # --quick checks that every section runs, not the numbers: 8 + 4 elements compile fastest.
    elements = {"n_free": 8, "n_disk": 4} if quick else {}
    res["elements"] = elements or "Config() defaults"
    if "forward" in args.sections:
        res["forward"] = forward(args.models, t_end, args.repeats, log, elements)
    compiled = None
    if "gradients" in args.sections:
        res["gradients"], compiled, _ = gradients(grad_t_end, args.repeats, log, elements)
    if "memory" in args.sections:
        res["memory"] = memory(grad_t_end, compiled, log, elements)
    if "batch" in args.sections:
        res["batch"] = batch(sizes, batch_t_end, args.repeats, log, elements)
    if "jobs" in args.sections:
        import jobs

        baseline = json.loads(jobs.BASELINE.read_text()) if jobs.BASELINE.is_file() and not quick else {}
        res["jobs"] = jobs.compare(jobs.run(jobs.CASES, quick, log), baseline)
    res["total_s"] = round(time.perf_counter() - start, 1)
    res["machine"]["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    print(f"# {info['processor']}, {info['nproc']} CPUs, jax {info['jax']} ({info['backend']}: "
          f"{', '.join(info['devices'])}), load at start {info['loadavg_1_5_15']}, at end "
          f"{res['machine']['loadavg_end']}; total {res['total_s']} s\n")
    print(table(res))
    if "jobs" in res:
        print("\n## whole jobs (benchmarks/jobs.py)\n\n" + jobs.table(res["jobs"], baseline))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=2, ensure_ascii=False)
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
