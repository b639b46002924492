"""jaxspread: a differentiable axisymmetric Stokes simulator of immune-cell spreading.

Francis & Heinrich's Brownian and protrusive zipper models (docs/model.md): `simulate` runs one
cell or a batch; `make_simulator` gives the pure, differentiable time loop. Enable float64 in
your entry point (`jax.config.update("jax_enable_x64", True)`); the package does not change it
at import, and refuses to run without it.
"""

import os

# One BLAS thread unless the user chose otherwise: on small CPUs OpenBLAS's spinning worker
# threads compete with XLA's thread pool and make each dense solve ~1.5× slower. It only has to
# be set before the first linear solve, so setting it here is early enough.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .batch import broadcast_params, stack_params  # noqa: E402
from .contact import ContactRule, ContinuumContact, DiscreteContact  # noqa: E402
from .driver import Interrupted, simulate  # noqa: E402
from .models import MODELS, Adhesion, AdhesionEnergy, Cortex, Model, Protrusion, Stress, get_model  # noqa: E402
from .params import Params, params_from_strings, validate  # noqa: E402
from .stepping import Explicit, SemiImplicit  # noqa: E402
from .timeloop import Config, Defect, Status, Trajectory, make_simulator  # noqa: E402

__all__ = [
    "Adhesion", "AdhesionEnergy", "Config", "ContactRule", "ContinuumContact", "Cortex", "Defect", "DiscreteContact",
    "Explicit",
    "Interrupted", "MODELS", "Model", "Params", "Protrusion", "SemiImplicit", "Status", "Stress",
    "Trajectory", "broadcast_params", "get_model", "make_simulator", "params_from_strings",
    "simulate", "stack_params", "validate",
]
