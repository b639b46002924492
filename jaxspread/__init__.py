"""jaxspread: a differentiable axisymmetric Stokes simulator of immune-cell spreading.

Francis & Heinrich's Brownian and protrusive zipper models (see README and MODEL.md), as one
jit-compiled `lax.scan` over a boundary-integral Stokes step. Enable float64 in your entry point
(`jax.config.update("jax_enable_x64", True)`); the package does not change it at import.
"""

import os

# One BLAS thread unless the user chose otherwise: on small CPUs OpenBLAS's spinning worker
# threads compete with XLA's thread pool and make each dense solve ~1.5× slower. It only has to
# be set before the first linear solve, so setting it here is early enough.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .models import Model as Model  # noqa: E402
from .models import MODELS as MODELS  # noqa: E402
from .models import get_model as get_model  # noqa: E402
from .params import Params as Params  # noqa: E402
from .params import validate as validate  # noqa: E402
from .stepping import Explicit as Explicit  # noqa: E402
from .stepping import SemiImplicit as SemiImplicit  # noqa: E402
from .timeloop import Config as Config  # noqa: E402
from .timeloop import Trajectory as Trajectory  # noqa: E402
from .timeloop import make_simulator as make_simulator  # noqa: E402
from .timeloop import simulate as simulate  # noqa: E402
from .batch import broadcast_params as broadcast_params  # noqa: E402
from .batch import simulate_batch as simulate_batch  # noqa: E402
from .batch import stack_params as stack_params  # noqa: E402
