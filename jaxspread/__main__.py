"""`python -m jaxspread`: the same command line as the `jaxspread` console script."""

import sys

from jaxspread_cli import main

sys.exit(main())
