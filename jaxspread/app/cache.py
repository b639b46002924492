"""The persistent XLA compilation cache: compile a program once per machine, not once per process.

A fit or a simulation compiles a few large programs (tens of seconds each on a small CPU); the
cache keeps them on disk, keyed by the program, its compile options and the jax/jaxlib version,
so a second process with the same shapes loads them instead. Where it lives (first that applies):
the `--cache-dir` option of the command line, the environment variable `JAXSPREAD_CACHE_DIR`,
jax's own `JAX_COMPILATION_CACHE_DIR`, else a per-user folder (`$XDG_CACHE_HOME/jaxspread/xla`,
by default `~/.cache/jaxspread/xla`). `--no-cache`, or `JAXSPREAD_CACHE_DIR=off`, turns it off.

Entries are a few MB per program and are never evicted (jax evicts only with the `filelock`
package installed): the folder can be deleted at any time. The package never turns it on at
import: entry points (the command line, the notebooks, the test suite) call `enable`.
"""

from __future__ import annotations

import os
import pathlib

__all__ = ["ENV", "cache_dir", "enable"]

ENV = "JAXSPREAD_CACHE_DIR"
_OFF = {"off", "none", "0", "false", "no"}
# Programs that compile faster than this are not written (jax's default is 1 s; the onset
# searches and residual programs of a fit compile in 0.1–1 s each and add up).
MIN_COMPILE_SECONDS = 0.2


def default_dir() -> pathlib.Path:
    """The per-user cache folder: `$XDG_CACHE_HOME/jaxspread/xla` (default `~/.cache/jaxspread/xla`)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "jaxspread" / "xla"


def cache_dir(option: str | None = None, disabled: bool = False) -> pathlib.Path | None:
    """The cache folder to use, or None when the cache is off (see the module docstring)."""
    if disabled:
        return None
    for value in (option, os.environ.get(ENV), os.environ.get("JAX_COMPILATION_CACHE_DIR")):
        if value is not None and value.strip():
            return None if value.strip().lower() in _OFF else pathlib.Path(value).expanduser()
    return default_dir()


def enable(option: str | None = None, disabled: bool = False) -> pathlib.Path | None:
    """Point jax's persistent compilation cache at `cache_dir(option, disabled)`; returns it.

    A folder that cannot be created leaves the cache off (a warning, not an error: the cache
    only saves time). Call it before the first compilation.
    """
    import jax

    path = cache_dir(option, disabled)
    if path is None:
        jax.config.update("jax_compilation_cache_dir", None)
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        import warnings

        warnings.warn(f"compilation cache off: cannot create {path} ({e.strerror})", stacklevel=2)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
