"""Running a model in time: the time loop, batches of cells, several processes, the entry point.

- `timeloop`: `Config`, `Status`, `Trajectory`, one pure step (`Stepper`) and `make_simulator`
  (the differentiable `lax.scan`);
- `batch`: batches of cells (`Params` holding 1-D arrays) and their device mesh;
  `distributed`: several processes as one JAX runtime;
- `driver`: `simulate`, the one entry point for concrete runs (chunks, progress, Ctrl-C);
- `drop`: a free viscous drop relaxing under tension (the solver's time-integration check).

Layering (tests/test_layering.py): a module here imports `simulation`, `physics` and `numerics`,
never `inference` or `app`, nor the package root. The root (`jaxspread/__init__.py`) re-exports
the public API of these three layers, so `from jaxspread import …` belongs to the layers above.
"""
