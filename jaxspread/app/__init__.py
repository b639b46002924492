"""The application: the `jaxspread` command line, the files it writes and the figures it draws.

- `main`: the console script (`jaxspread`, `python -m jaxspread`): one parser over every command;
- `cli`: the `simulate` and `params` commands and the options commands share; `fit_cli`: the
  `fit` and `demo` commands;
- `console`: where a command's lines go (progress, results, run.log, `--json`);
- `output`: folders, CSV, NPZ and the one JSON writer; `provenance`: what made a file, when;
- `fit_output`: fit.json and the posterior's folder; `petab_export`: the problem as PEtab tables;
- `plotting`: figures of trajectories; `fit_plots`: figures of fits, searches, profiles and
  populations;
- `cache`: the persistent XLA compilation cache the entry points turn on.

Layering (tests/test_layering.py): the top layer; it may import every layer below
(`inference`, `simulation`, `physics`, `numerics`, the package root), and nothing imports it but
`jaxspread/__main__.py`. Inference returns results; only this layer writes and draws them.
"""
