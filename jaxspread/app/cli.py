"""The `simulate` and `params` commands of the `jaxspread` command line, and what commands share.

The console script's dispatcher (`jaxspread.app.main`) registers these next to `jaxspread.app.fit_cli`'s `fit`
and `demo`; this module never imports `jaxspread.inference`.

`jaxspread simulate --model M --out DIR [--set name=value ...] [--density RHO] [--shifts K]
[--no-gif]` runs `jaxspread.simulate` once (K lateral shifts of the discrete rings,
site_shift = k/K, are one batch) and writes `trajectory.csv` (time_s, contact_area_um2,
cell_area_um2, tension_mN_per_m, protrusion_Pa, contact_radius_um, volume_um3, plus bound_sites
for the discrete models and contact_area_um2_shift<k> with shifts; means over shifts),
`shapes.npz` (t, r, z; pole first), `summary.json` (with the seconds spent compiling, running and
writing), `area.png`, `tension_protrusion.png`, `shapes.png` (`--format pdf|svg` for other
formats, `--dpi N`) and `spreading.gif` (not with --no-gif): the save times a run reached, also when it failed or was interrupted; and `run.log`.

What `simulate`, `fit` and `demo` share (`add_output_options`): progress on stderr (none with
--quiet), results on stdout (with --json, one JSON summary instead), both in DIR/run.log
(`jaxspread.app.console`); an output folder holding the files of an earlier run is refused unless
--overwrite, which removes them first (`output.claim_out_dir`).

Neither this module nor `jaxspread.app.plotting` imports matplotlib at module level: only the
plotting functions do, when they run.

Exit status (every command): 0 done, 1 the run failed (what it computed is written), 2 bad input
(one line on stderr naming the option), 130 interrupted by Ctrl-C (what was computed is kept).
"""

import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from . import output, plotting, provenance
from .console import LOG_FILE
from ..physics.params import FIELDS, Params, names, params_from_strings
from ..simulation.timeloop import MAX_ELEMENTS, MAX_RUN_STEPS, step_budget

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130

# Bounds of the options, so that a mistyped value fails while parsing instead of after a
# compile: run time grows with t_end, memory with the saves and the batch, the dense solves as
# (elements)³ (the element and step limits are the library's).
T_END_MAX = 1e4  # s
N_SAVE_MAX = 10001
SHIFTS_MAX = 64
PROGRESS_LINES = 10  # about this many progress lines per run (at most)


def error(command, message, status=EXIT_USAGE, kind="error"):
    """Print `jaxspread COMMAND: KIND: MESSAGE` as one line on stderr; return `status`."""
    text = " ".join(str(message).split())
    print(f"jaxspread {command}: {kind}: {text}", file=sys.stderr, flush=True)
    return status


def number(lower, upper, integer=False, lower_open=False):
    """An argparse type: a finite number (or integer) in [lower, upper] ((lower, upper] if open)."""
    kind = "an integer" if integer else "a number"

    def parse(text):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}") from None
        low_ok = value > lower if lower_open else value >= lower
        if not (math.isfinite(value) and low_ok and value <= upper):
            shown = f"{'(' if lower_open else '['}{lower:g}, {upper:g}]"
            raise argparse.ArgumentTypeError(f"must be {kind} in {shown}, got {text!r}")
        return value

    return parse


elements = number(8, MAX_ELEMENTS, integer=True)  # the argparse type of --n-free

SET_HELP = ("set a parameter of jaxspread.Params (repeatable), e.g. --set s0=0.4; "
            "`jaxspread params` lists every name with its unit, default and allowed range")


def add_set_option(parser, extra=""):
    """`--set NAME=VALUE` (repeatable), pointing to `jaxspread params`."""
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help=SET_HELP + extra)


ADHESION_HELP = ("continuum adhesion of brownian and protrusive-adhesion: the paper's force sum "
                 "(Eq 6; force, the default) or the energy-consistent traction that satisfies "
                 "Young–Dupré (energy; docs/model.md §5)")


LOWER_REFERENCE_HELP = ("the area dividing A_c in Eq 11's lower branch: the run's own A_c,trans "
                        "(consistent, the paper's, the default) or A_trans_ref as given (fixed, the "
                        "reference code's; docs/model.md §4)")


def add_output_options(parser):
    """`--quiet` and `--json` (where the command's lines go: `jaxspread.app.console`), `--overwrite`,
    and the figures' `--format` (`args.format`, one of `output.FIGURE_FORMATS`) and `--dpi`
    (`args.dpi`, dots per inch, None: each figure's own)."""
    group = parser.add_argument_group("output")
    group.add_argument("--format", choices=output.FIGURE_FORMATS, default=output.FIGURE_FORMATS[0],
                       help="file format of the figures (default: %(default)s; pdf and svg are vector art for "
                       "papers); spreading.gif stays a GIF")
    group.add_argument("--dpi", type=number(10, 1200), default=None, metavar="N",
                       help=f"resolution of the figures in dots per inch (default: each figure's own, "
                       f"{plotting.DPI} for simulate's; in a PDF or SVG it only sets that of raster parts)")
    group.add_argument("--overwrite", action="store_true",
                       help="remove the outputs of an earlier run from the output folder first (without it, "
                       "a folder holding them is refused); other files are left alone")
    group.add_argument("--quiet", action="store_true",
                       help=f"no progress on stderr ({LOG_FILE} in the output folder still gets it)")
    group.add_argument("--json", action="store_true",
                       help="print a JSON summary on stdout and nothing else (the result lines go to stderr "
                       "like progress)")


def add_model_options(parser):
    """`--adhesion {force,energy}` and `--lower-reference {consistent,fixed}` (model options)."""
    from ..physics.models import ADHESION_FORMS

    parser.add_argument("--adhesion", choices=tuple(ADHESION_FORMS), default=None, help=ADHESION_HELP)
    parser.add_argument("--lower-reference", choices=("consistent", "fixed"), default=None,
                        help=LOWER_REFERENCE_HELP)
    parser.add_argument("--eq11", choices=("smooth", "reference"), default=None,
                        help="protrusive and protrusive-adhesion: the paper's smoothed Eq 11 (smooth, the "
                        "default) or Eq 11 as the reference code's continuum runs evaluate it (reference: "
                        "sharp, A_trans_ref in both branches; docs/reference_audit.md)")


def model_from_args(name, adhesion=None, lower_reference=None, eq11=None, **options):
    """The model `name` with `--adhesion`, `--lower-reference`, `--eq11` (`ValueError` where they do not apply)."""
    from ..physics.models import get_model

    plain = get_model(name)
    if adhesion is not None:
        if plain.discrete or not plain.uses_density:
            raise ValueError(f"--adhesion applies to the models with continuum adhesion "
                             f"(brownian, protrusive-adhesion), not {name!r}")
        options["adhesion"] = adhesion
    if lower_reference is not None:
        if plain.protrusion is None:
            raise ValueError(f"--lower-reference applies to the models with protrusion, not {name!r}")
        options["lower_reference"] = lower_reference
    if eq11 is not None:
        if plain.protrusion is None or plain.discrete:
            raise ValueError(f"--eq11 applies to protrusive and protrusive-adhesion, not {name!r}")
        options["eq11"] = eq11
    return get_model(name, **options)


# ---------------------------------------------------------------------------------------------
# `jaxspread params`
# ---------------------------------------------------------------------------------------------


def param_rows():
    """(name, unit, default, allowed range, meaning) for every `Params` field, in order."""
    defaults = Params()
    rows = []
    for name in names():
        field = FIELDS[name]
        unit = "" if field.unit.startswith("(") else field.unit  # a description, not a unit
        rows.append((name, unit or "1", f"{getattr(defaults, name):g}", field.allowed(with_unit=False), field.meaning))
    return rows


def _cmd_params(args):
    header = ("name", "unit", "default", "allowed", "meaning")
    rows = param_rows()
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(4)]
    for row in [header, *rows]:
        print("  ".join(f"{c:<{w}}" for c, w in zip(row, widths)) + "  " + row[4])
    print("\nµ defaults to the model's viscosity (200 Pa·s brownian, 1660 Pa·s otherwise); set any "
          "field with --set NAME=VALUE.")
    return 0


def add_params(subparsers):
    p = subparsers.add_parser("params", help="list the model parameters: unit, default, range",
                              description="Every field of jaxspread.Params (the names --set "
                              "accepts) with its unit, default, allowed range and meaning.")
    p.set_defaults(handler=_cmd_params)


# ---------------------------------------------------------------------------------------------
# `jaxspread simulate`
# ---------------------------------------------------------------------------------------------


def progress_every(config, t_end):
    """Steps between progress lines: about `PROGRESS_LINES` per run (the library prints between
    chunks of `driver.CHUNK` steps, so a line comes at most once a chunk)."""
    from ..simulation.driver import CHUNK

    return max(CHUNK, int(step_budget(config, t_end) / PROGRESS_LINES))


def default_n_save(t_end):
    """Save every second between 20 and 200 s (21 to 201 saves)."""
    return int(min(201, max(21, round(t_end) + 1)))


def simulation_params(model, assignments=(), density=None, shifts=None):
    """`Params()` with µ = the model's viscosity, then `--set`, `--density` and `--shifts`.

    Raises `ValueError` (one line naming the option or parameter) for bad names or values,
    including a density outside the model's range.
    """
    given = {str(a).partition("=")[0].strip() for a in assignments}
    assignments = list(assignments)
    if density is not None:
        if "rho_l" in given:
            raise ValueError("give the ligand density once: --density or --set rho_l=..., not both")
        assignments.append(f"rho_l={density!r}")
    params = params_from_strings(Params(mu=model.viscosity), assignments)
    if shifts is not None:
        if not model.discrete:
            raise ValueError(f"--shifts applies to the discrete models, not {model.name!r}")
        if "site_shift" in given:
            raise ValueError("--shifts sets site_shift = k/K itself; drop --set site_shift")
        params = params.replace(site_shift=np.arange(shifts) / shifts if shifts > 1 else 0.0)
    model.check(params)
    return params


def trajectory_columns(traj, t_save, model):
    """Columns (name, values) of trajectory.csv, up to the last save time any member reached.

    Unreached save times are NaN; a batch (leading axis) gives the mean over its members and one
    contact-area column per member.
    """
    reached = np.isfinite(np.asarray(traj.t, dtype=float))

    def col(values):
        values = np.where(reached, np.asarray(values, dtype=float), np.nan)
        return values.mean(axis=0) if values.ndim == 2 else values

    fields = [("contact_area_um2", "contact_area"), ("cell_area_um2", "cell_area"),
              ("tension_mN_per_m", "tension"), ("protrusion_Pa", "protrusion"),
              ("contact_radius_um", "contact_radius"), ("volume_um3", "volume")]
    if model.discrete:
        fields.append(("bound_sites", "bound_sites"))
    columns = [("time_s", np.asarray(t_save, dtype=float))]
    columns += [(name, col(getattr(traj, field))) for name, field in fields]
    if reached.ndim == 2:
        area = np.where(reached, np.asarray(traj.contact_area, dtype=float), np.nan)
        columns += [(f"contact_area_um2_shift{k}", a) for k, a in enumerate(area)]
    keep = reached if reached.ndim == 1 else reached.any(axis=0)
    n_rows = int(np.flatnonzero(keep)[-1]) + 1 if keep.any() else 0
    return [(name, values[:n_rows]) for name, values in columns]


def last_state(columns):
    """(time s, contact area µm²) of the last save time whose mean contact area is known."""
    data = dict(columns)
    known = np.flatnonzero(np.isfinite(data["contact_area_um2"]))
    if not known.size:
        return math.nan, math.nan
    return float(data["time_s"][known[-1]]), float(data["contact_area_um2"][known[-1]])


def write_outputs(out, traj, t_save, cols, shifts, title, gif=True, fmt=output.FIGURE_FORMATS[0], dpi=None):
    """Write the trajectory's files into `out`; returns their names (plots need ≥ 2 saves).

    `cols` are its `trajectory_columns`. With shifts, the shapes are those of the first shift
    (all are in shapes.npz as r_shifts, z_shifts). `gif` False leaves out spreading.gif. The
    figures are drawn in the format `fmt` at `dpi` dots per inch (`plotting.save`).
    """
    n = len(cols[0][1])
    output.write_csv(out / "trajectory.csv", cols)
    r, z = np.asarray(traj.r), np.asarray(traj.z)
    extra = {}
    if r.ndim == 3:
        extra = {"r_shifts": r[:, :n], "z_shifts": z[:, :n], "site_shift": np.asarray(shifts)}
        r, z = r[0], z[0]
    area = np.asarray(traj.contact_area)
    area = area[0] if area.ndim == 2 else area
    output.write_npz(out / "shapes.npz", t=np.asarray(t_save)[:n], r=r[:n], z=z[:n], **extra)
    files = ["trajectory.csv", "shapes.npz"]
    data = dict(cols)
    t = data["time_s"]
    drawn = np.isfinite(r[:n, 0]) & np.isfinite(area[:n])
    if n >= 2 and drawn.sum() >= 2:
        members = [v for k, v in data.items() if k.startswith("contact_area_um2_shift")] or None
        figures = {name: output.figure_file(name, fmt) for name in ("area", "tension_protrusion", "shapes")}
        plotting.plot_area(out / figures["area"], t, data["contact_area_um2"], title, members, dpi=dpi)
        plotting.plot_tension_protrusion(out / figures["tension_protrusion"], t,
                                         data["tension_mN_per_m"], data["protrusion_Pa"], title, dpi=dpi)
        plotting.plot_shapes(out / figures["shapes"], t[drawn], r[:n][drawn], z[:n][drawn], title, dpi=dpi)
        files += list(figures.values())
        if gif:
            plotting.write_gif(out / "spreading.gif", t[drawn], r[:n][drawn], z[:n][drawn],
                               area[:n][drawn], title)
            files.append("spreading.gif")
    return files


COMPILE_EVENTS = ("/jax/core/compile/jaxpr_trace_duration",
                  "/jax/core/compile/jaxpr_to_mlir_module_duration",
                  "/jax/core/compile/backend_compile_duration")


def union_length(spans):
    """The total length of the union of the intervals `spans`, (start, end) pairs."""
    total, reach = 0.0, -math.inf
    for start, end in sorted(spans):
        if end > reach:
            total += end - max(start, reach)
            reach = end
    return total


class CompileClock:
    """A context manager: `seconds`, the wall time JAX spent compiling within the block.

    Compiling is what JAX reports (`jax.monitoring` time spans, `COMPILE_EVENTS`) as tracing a
    jitted function, lowering it to MLIR and compiling it with XLA (or loading it from the
    persistent compilation cache), on each first call; the clock takes the union of those
    spans, so that a trace within a trace counts once.
    """

    def __init__(self):
        self.spans = []

    def _record(self, event, start, end, **_):
        if event in COMPILE_EVENTS:
            self.spans.append((start, end))

    def __enter__(self):
        import jax.monitoring

        jax.monitoring.register_event_time_span_listener(self._record)
        return self

    def __exit__(self, *exc):
        import jax.monitoring

        jax.monitoring.unregister_event_time_span_listener(self._record)

    @property
    def seconds(self):
        return union_length(self.spans)


def _run(params, model, t_save, config):
    """`jaxspread.simulate`; returns (trajectory, interrupted?)."""
    from .. import Interrupted, simulate

    try:
        return simulate(params, model, t_save, config), False
    except Interrupted as stop:
        return stop.trajectory, True


def _cmd_simulate(args):
    from .. import Config, Status

    try:
        model = model_from_args(args.model, args.adhesion, args.lower_reference, args.eq11)
        params = simulation_params(model, args.set, args.density, args.shifts)
        n_free = args.n_free or Config().n_free
        config = Config(n_free=n_free, n_disk=args.n_disk or max(n_free // 2, 4),
                        max_steps=args.max_steps)
        config = dataclasses.replace(config, progress=progress_every(config, args.t_end))
        out, created = output.prepare_out_dir(args.out)
        output.claim_out_dir(out, args.overwrite)
    except ValueError as e:
        return error("simulate", e)
    console = args.console
    console.open_log(out / LOG_FILE)
    n_save = args.n_save or default_n_save(args.t_end)
    t_save = np.linspace(0.0, args.t_end, n_save)
    shifts = None if args.shifts is None else np.asarray(params.site_shift).reshape(-1)
    what = f"{args.shifts} site shifts in one batch" if args.shifts else "one run"
    print(f"jaxspread simulate: model {model.name}, µ = {float(params.mu):g} Pa·s, "
          f"ρ_l = {float(np.max(params.rho_l)):g} µm⁻², 0–{args.t_end:g} s ({n_save} saves), "
          f"{what}, {config.n_free} + {config.n_disk} elements; compiling…", flush=True)
    t0 = time.perf_counter()
    try:
        with CompileClock() as clock:
            traj, interrupted = _run(params, model, t_save, config)
    except ValueError as e:  # the library's checks of the run as a whole (size, memory)
        console.drop_log()
        output.remove_if_empty(created)
        return error("simulate", e)
    except KeyboardInterrupt:  # before the first chunk of steps: nothing computed
        console.drop_log()
        output.remove_if_empty(created)
        return error("simulate", "before the first step; nothing written", EXIT_INTERRUPTED,
                     kind="interrupted")
    except (RuntimeError, MemoryError) as e:  # XLA errors (out of memory, ...) are RuntimeErrors
        console.drop_log()
        output.remove_if_empty(created)
        return error("simulate", f"the run failed: {e}", EXIT_FAILED)
    wall = time.perf_counter() - t0
    title = f"{model.name}, ρ_l = {float(np.max(params.rho_l)):g} µm⁻²" if model.uses_density else model.name
    cols = trajectory_columns(traj, t_save, model)
    t1 = time.perf_counter()
    files = write_outputs(out, traj, t_save, cols, shifts, title, gif=not args.no_gif, fmt=args.format, dpi=args.dpi)
    writing = time.perf_counter() - t1
    t_last, area_last = last_state(cols)
    status = Status(int(np.max(traj.status)))
    steps = np.asarray(traj.steps)
    summary = {
        "model": model.name,
        "parameters": {k: np.asarray(getattr(params, k)).tolist() for k in names()},
        "config": {"n_free": config.n_free, "n_disk": config.n_disk, "max_steps": args.max_steps},
        "t_end_s": args.t_end,
        "n_save": n_save,
        "site_shifts": None if shifts is None else shifts.tolist(),
        "status": int(status),
        "message": traj.message(),
        "steps": steps.tolist(),
        "last_time_s": t_last,
        "last_contact_area_um2": area_last,
        "last_state_reason": None if math.isfinite(t_last) else f"no save time was reached: {traj.message()}",
        # Seconds: wall_s is simulate's call, compile_s of it JAX's compiling (`CompileClock`),
        # run_s the rest (the steps and the host's work between chunks of them); output_s is
        # writing the files above, summary.json itself left out.
        "wall_s": wall,
        "compile_s": clock.seconds,
        "run_s": wall - clock.seconds,
        "output_s": writing,
        "files": files + ["summary.json", LOG_FILE],
        "provenance": provenance.record(args.command_line, args.started_utc, model, config),
    }
    output.write_json(out / "summary.json", summary)
    console.document(summary)
    reached = f"contact area {area_last:.2f} µm² at t = {t_last:g} s"
    wrote = f"wrote {', '.join(summary['files'])} to {out}"
    if interrupted:
        return error("simulate", f"{reached}; {wrote}", EXIT_INTERRUPTED, kind="interrupted")
    steps_text = f"{int(steps.min())}" if steps.size == 1 else f"{int(steps.min())}–{int(steps.max())}"
    console.result(f"done: {steps_text} steps in {wall:.1f} s ({clock.seconds:.1f} s of it compiling); {reached}",
                   wrote)
    if status != Status.OK:
        return error("simulate", f"the run stopped early: {failure(traj, args.t_end, args.max_steps)}; "
                     f"last reached: {reached}", EXIT_FAILED)
    return 0


def failure(traj, t_end, max_steps=None):
    """Why a run stopped, in the command line's terms. A step budget that runs out although the
    library sized it (`max_steps` None) is either a time step that collapsed, which more steps
    do not cure, or a step that stayed small but went on (the Brownian zipper's plateau at
    10⁴ µm⁻², docs/numerics.md §8): then the budget that would reach `t_end` at the pace so
    far, with 10 % to spare, is suggested, if it is within `MAX_RUN_STEPS`."""
    from .. import Status

    codes = np.atleast_1d(traj.status)
    if Status(int(np.max(codes))) != Status.MAX_STEPS:
        return traj.message()
    if max_steps:
        return f"{traj.message()} (raise --max-steps)"
    stopped = codes == Status.MAX_STEPS
    steps = int(np.max(np.atleast_1d(traj.steps)[stopped]))
    reached = float(np.min(np.atleast_1d(traj.fail_time)[stopped]))
    needed = int(np.ceil(1.1 * steps * t_end / reached)) if reached > 0 else MAX_RUN_STEPS + 1
    if needed <= MAX_RUN_STEPS:
        return (f"the default step budget ran out: {steps} steps reached t = {reached:.3g} s of {t_end:g} s "
                f"(a mean step of {reached / steps:.2g} s); at that pace --max-steps {needed} reaches the end")
    return (f"the time step became too small: {steps} steps reached only t = {reached:.3g} s "
            f"of {t_end:g} s (check the parameters)")


def add_simulate(subparsers):
    from ..physics.models import MODELS

    p = subparsers.add_parser(
        "simulate",
        help="simulate one model version; write trajectory.csv, shapes.npz, figures and a GIF",
        description="Simulate the spreading of one cell (units: µm, s, Pa, mN/m, µm⁻²) and write "
        "DIR/trajectory.csv, shapes.npz, summary.json, area.png, tension_protrusion.png, "
        "shapes.png (or .pdf, .svg: --format), spreading.gif (not with --no-gif) and run.log. Exit "
        "status 1 if the run stopped early and 130 if interrupted (what was computed is written in "
        "both cases), 2 for bad options.",
    )
    p.add_argument("--model", required=True, choices=tuple(MODELS), help="model version")
    add_model_options(p)
    add_set_option(p, "; µ defaults to the model's viscosity")
    p.add_argument("--density", type=float, metavar="RHO",
                   help="ligand density ρ_l (µm⁻²; same as --set rho_l=RHO; default 1000)")
    p.add_argument("--t-end", type=number(0, T_END_MAX, lower_open=True), default=200.0,
                   metavar="S", help=f"simulated time (s, at most {T_END_MAX:g}; default: %(default)g)")
    p.add_argument("--n-save", type=number(2, N_SAVE_MAX, integer=True), metavar="K",
                   help="number of save times from 0 to --t-end (default: one per second, at "
                   "least 21 and at most 201)")
    p.add_argument("--shifts", type=number(1, SHIFTS_MAX, integer=True), metavar="K",
                   help="discrete models: average over K lateral shifts of the ligand rings, "
                   "site_shift = k/K, in one batch")
    p.add_argument("--max-steps", type=number(1, MAX_RUN_STEPS, integer=True), metavar="N",
                   help="step budget (default: sized by the library from --t-end)")
    p.add_argument("--n-free", type=elements, metavar="N",
                   help="free-surface elements (default: jaxspread.Config().n_free); the contact "
                   "disk gets N/2, at least 4")
    p.add_argument("--n-disk", type=number(4, MAX_ELEMENTS, integer=True), metavar="N",
                   help="contact-disk elements (default: half of --n-free, at least 4)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory (created if needed)")
    p.add_argument("--no-gif", action="store_true",
                   help="do not write spreading.gif (for batch runs; every other file is the same)")
    add_output_options(p)
    p.set_defaults(handler=_cmd_simulate)
