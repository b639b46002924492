"""Test configuration: every simulator test runs in float64 (set here, not at import).

One persistent XLA compilation cache serves the whole test session: the pytest-xdist workers,
the `jaxspread` commands a test runs twice (a fit and its `--resume`) and the notebook kernels
compile many identical programs, which are then compiled once. The folder is made by the first
process (the xdist controller, whose environment the workers inherit) and removed when it exits;
a cache folder set by the user (JAX_COMPILATION_CACHE_DIR) is used and kept. Loading from it
logs a spurious "XLA:CPU AOT result ... +prefer-no-gather" error line per program on jax 0.10.1
(jax-ml/jax#38445: tuning flags checked as CPU features); it is harmless and only shows with -s.
"""

import atexit
import os
import shutil
import tempfile

# One BLAS thread: on a 2-core machine OpenBLAS's spinning worker threads compete with XLA's
# thread pool and make every dense solve after a large XLA computation ~1.5× slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _cache = tempfile.mkdtemp(prefix="jaxspread-test-xla-cache-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
