"""jaxspread: a differentiable axisymmetric Stokes simulator of immune-cell spreading.

Francis & Heinrich's Brownian and protrusive zipper models (docs/model.md): `simulate` runs one
cell or a batch; `make_simulator` gives the pure, differentiable time loop. Enable float64 in
your entry point (`jax.config.update("jax_enable_x64", True)`); the package does not change it
at import, and refuses to run without it.

The package is layered, each layer importing only those below it (docs/architecture.md;
tests/test_layering.py checks it):

- `jaxspread.numerics`: the discretisation (quadrature, geometry, kernels, Stokes solver, steppers);
- `jaxspread.physics`: the model (parameters, laws, stresses, adhesion, contact, model versions);
- `jaxspread.simulation`: running a model in time (time loop, batches, processes, `simulate`);
- `jaxspread.inference`: fitting models to contact-area curves (returns results, writes nothing);
- `jaxspread.app`: the `jaxspread` command line, output files and figures.

This module re-exports the public API of the first three; `jaxspread.inference` and
`jaxspread.app` are imported on their own.
"""

import os

# One BLAS thread unless the user chose otherwise: on small CPUs OpenBLAS's spinning worker
# threads compete with XLA's thread pool and make each dense solve ~1.5× slower. It only has to
# be set before the first linear solve, so setting it here is early enough.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .simulation.batch import broadcast_params, stack_params  # noqa: E402
from .physics.contact import ContactRule, ContinuumContact, DiscreteContact  # noqa: E402
from .simulation.driver import Interrupted, simulate  # noqa: E402
from .physics.models import MODELS, Adhesion, AdhesionEnergy, Cortex, Model, Protrusion, Stress, get_model  # noqa: E402
from .physics.params import Params, params_from_strings, validate  # noqa: E402
from .numerics.stepping import Explicit, SemiImplicit  # noqa: E402
from .simulation.timeloop import Config, Defect, Status, Trajectory, make_simulator  # noqa: E402

__all__ = [
    "Adhesion", "AdhesionEnergy", "Config", "ContactRule", "ContinuumContact", "Cortex", "Defect", "DiscreteContact",
    "Explicit",
    "Interrupted", "MODELS", "Model", "Params", "Protrusion", "SemiImplicit", "Status", "Stress",
    "Trajectory", "broadcast_params", "get_model", "make_simulator", "params_from_strings",
    "simulate", "stack_params", "validate",
]
