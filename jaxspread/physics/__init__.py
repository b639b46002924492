"""The model: parameters, constitutive laws, surface stresses, adhesion and contact rules.

- `params`: the physical parameters (`Params`), their units, defaults and validation;
- `laws`: tension, protrusion strength, bond threshold (the paper's Eqs 1, 11–13);
- `stresses`: cortex and protrusion stresses on the free surface (Eqs 4, 7, 8, 13);
- `adhesion`: the continuum adhesion stress (Eq 6); `contact`: the contact rules;
- `analytic`: closed forms (spherical cap, Young–Dupré, Stokes flows) used by the models and to
  validate the solver;
- `models`: the paper's model versions as values (`Model`, `MODELS`, `get_model`).

Layering (tests/test_layering.py): a module here imports `jaxspread.physics` and
`jaxspread.numerics` (a model is evaluated on a discretised contour: `geometry`, `quadrature`,
`elliptic`), never `simulation`, `inference` or `app`, nor the package root.
"""
