"""Test configuration: every simulator test runs in float64 (set here, not at import)."""

import os

# One BLAS thread: on a 2-core machine OpenBLAS's spinning worker threads compete with XLA's
# thread pool and make every dense solve after a large XLA computation ~1.5× slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
