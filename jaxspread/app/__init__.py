"""The application layer: the `jaxspread` command line (`main`), its commands, output files and plots."""
