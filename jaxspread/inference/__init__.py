"""Fitting jaxspread models to RICM contact-area curves: the inference layer.

- data: `load_curves`, `write_curves`, `CurveSet`, `Curve`, `DataError` (`jaxspread.inference.data`);
- the paper's analysis (Fig 2): `fit_sigmoids`, `SigmoidFit` (`jaxspread.inference.sigmoids`), `summarize`,
  `format_table` (`jaxspread.inference.metrics`);
- model fits: `FitProblem`, `ErrorModel`, `fit`, `FitResult`, the global search `MultiStart`,
  the intervals `Profiles` and `profile_likelihood`, the loss's `Roughness`, the weights' `Reweighting`
  (σ at the fitted model), the solvers `LevenbergMarquardt` and
  `OptaxSolver` (`jaxspread.inference.problem`, `jaxspread.inference.fitter`, `jaxspread.inference.search`, `jaxspread.inference.intervals`,
  `jaxspread.inference.roughness`, `jaxspread.inference.reweighting`, `jaxspread.inference.solvers`);
- Bayesian posterior by NUTS: `Posterior`, `sample_posterior`, `PosteriorResult`
  (`jaxspread.inference.posterior`; the `posterior` extra: blackjax, arviz);
- cell-to-cell variability: `RandomEffects`, `fit_population`, `PopulationResult`
  (`jaxspread.inference.population`);
- bundled synthetic data: `example_data_path` (`jaxspread.inference.example`).

Layering (tests/test_layering.py): a module here imports `jaxspread.inference`, the package root
(`from jaxspread import Config, …`) and the core below it (`simulation`, `physics`, `numerics`),
never `jaxspread.app`. It returns results; apart from the data format's reader and writer
(`data`) it writes no files and draws nothing: the figures are
`jaxspread.app.fit_plots` (`plot_fit`, `plot_waterfall`, `plot_profiles`, `plot_population`,
`plot_posterior`, `plot_summary`), the files `jaxspread.app.fit_output` (`save_fit`, the one
fit.json writer, and `save_posterior`).
"""

from .data import Curve as Curve
from .data import CurveSet as CurveSet
from .data import DataError as DataError
from .data import OBSERVABLE_COLUMNS as OBSERVABLE_COLUMNS
from .data import load_curves as load_curves
from .data import write_curves as write_curves
from .example import example_data_path as example_data_path
from .fitter import FitResult as FitResult
from .fitter import fit as fit
from .fitter import load_result as load_result
from .intervals import Profile as Profile
from .intervals import Profiles as Profiles
from .intervals import profile_likelihood as profile_likelihood
from .metrics import format_table as format_table
from .metrics import summarize as summarize
from .population import PopulationResult as PopulationResult
from .population import RandomEffects as RandomEffects
from .population import fit_population as fit_population
from .population import format_population as format_population
from .problem import OBSERVABLE_ERRORS as OBSERVABLE_ERRORS
from .posterior import Posterior as Posterior
from .posterior import PosteriorResult as PosteriorResult
from .posterior import sample_posterior as sample_posterior
from .problem import ErrorModel as ErrorModel
from .problem import FiniteDifferences as FiniteDifferences
from .problem import FitProblem as FitProblem
from .problem import ForwardMode as ForwardMode
from .reweighting import Reweighting as Reweighting
from .roughness import Roughness as Roughness
from .search import MultiStart as MultiStart
from .sigmoids import SigmoidFit as SigmoidFit
from .sigmoids import fit_sigmoids as fit_sigmoids
from .solvers import LevenbergMarquardt as LevenbergMarquardt
from .solvers import OptaxSolver as OptaxSolver
