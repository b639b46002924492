"""The discretisation, independent of any model: the bottom layer of jaxspread.

- `quadrature`: one-dimensional rules on [0, 1]; `elliptic`: K(m) and E(m) in JAX;
- `spectral`: trigonometric bases of one meridian segment; `geometry`: axisymmetric contours
  built from them (normals, curvatures, areas, redistribution);
- `kernels`: the ring Stokeslet and stresslet; `stokes`: the boundary-integral Stokes solver;
- `stepping`: how one time step turns a traction into a node displacement (`Explicit`,
  `SemiImplicit`).

Layering (tests/test_layering.py): a module here imports only other modules of
`jaxspread.numerics` (and third-party packages), never `physics`, `simulation`, `inference` or
`app`, nor the package root. What a module needs from a layer above is passed in as a value.
"""
