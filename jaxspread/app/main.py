"""The `jaxspread` console script: one command line over the simulator and the inference layer.

It sits in the application layer because it imports both: `jaxspread.app.cli` registers `simulate`
and `params` (the simulator, which never imports `jaxspread.inference`), `jaxspread.app.fit_cli`
registers `fit` and `demo`.
Every command prints an error as one line on stderr: exit status 2 for bad input, 1 for a run
that failed, 130 for Ctrl-C; progress goes to stderr and results to stdout (`jaxspread.app.console`).
"""

import argparse
import sys


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (exit status 2), with a pointer to
    `--help` instead of the usage text."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser():
    """The argument parser of every command (each subparser sets its `handler`)."""
    from jaxspread.app.fit_cli import add_demo, add_fit
    from jaxspread.app.cli import add_params, add_simulate
    from jaxspread.app.provenance import version

    parser = Parser(
        prog="jaxspread",
        description="Differentiable axisymmetric Stokes simulator of immune-cell spreading "
        "(units: µm, s, Pa, mN/m).",
    )
    parser.add_argument("--version", action="version", version=f"jaxspread {version()}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_demo(subparsers)
    add_fit(subparsers)
    add_simulate(subparsers)
    add_params(subparsers)
    for command in subparsers.choices.values():
        add_cache_options(command)
    return parser


def add_cache_options(parser):
    """`--cache-dir` and `--no-cache`: where compiled programs are kept (`jaxspread.app.cache`)."""
    from jaxspread.app.cache import ENV, default_dir

    group = parser.add_argument_group("compilation cache")
    group.add_argument("--cache-dir", default=None, metavar="DIR",
                       help=f"keep compiled programs in DIR, so that the next run loads them instead of "
                       f"compiling (default: ${ENV}, else {default_dir()}; {ENV}=off turns it off)")
    group.add_argument("--no-cache", action="store_true", help="compile everything anew, keep nothing")


def _interrupted():
    print("jaxspread: interrupted", file=sys.stderr, flush=True)
    return 130


def main(argv=None):
    """Parse `argv` (default: `sys.argv[1:]`), run the command; returns the exit status.

    The commands that run something (those with `--quiet` and `--json`: simulate, fit, demo) run
    inside a `jaxspread.app.console.Console` (`args.console`): progress to stderr, results to stdout,
    both to the output folder's run.log. `args.command_line` (program name first) and
    `args.started_utc` are the provenance of their output (`jaxspread.app.provenance`).
    """
    from jaxspread.app.provenance import utc_now

    started = utc_now()
    command_line = ["jaxspread", *(sys.argv[1:] if argv is None else argv)]
    try:
        args = build_parser().parse_args(argv)
        args.command_line, args.started_utc = command_line, started
        import jax

        from jaxspread.app import cache
        from jaxspread.app.console import Console

        jax.config.update("jax_enable_x64", True)
        cache.enable(args.cache_dir, args.no_cache)
        if not hasattr(args, "json"):
            return args.handler(args)
        args.console = Console(quiet=args.quiet, json=args.json)
        with args.console.capture():
            try:
                return args.handler(args)
            except KeyboardInterrupt:
                return _interrupted()
    except KeyboardInterrupt:
        return _interrupted()


if __name__ == "__main__":
    sys.exit(main())
