"""`python -m jaxspread`: the same command line as the `jaxspread` console script."""

import sys

from jaxspread.app.main import main

sys.exit(main())
