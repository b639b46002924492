"""Test configuration: every simulator test runs in float64 (set here, not at import).

The suite uses the persistent XLA compilation cache of the command line (`jaxspread.app.cache`: the
per-user folder, or JAXSPREAD_CACHE_DIR / JAX_COMPILATION_CACHE_DIR; JAXSPREAD_CACHE_DIR=off
turns it off): the pytest-xdist workers, the `jaxspread` commands a test runs (a fit and its
`--resume`) and the notebook kernels compile many identical programs, which are then compiled
once per machine. It is passed on through JAX_COMPILATION_CACHE_DIR, which the workers, the
commands and the kernels inherit.
"""

import os

# One BLAS thread: on a 2-core machine OpenBLAS's spinning worker threads compete with XLA's
# thread pool and make every dense solve after a large XLA computation ~1.5× slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from jaxspread.app import cache  # noqa: E402

_cache = cache.enable()
if _cache is not None:
    os.environ["JAX_COMPILATION_CACHE_DIR"] = str(_cache)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
