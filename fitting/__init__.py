"""Fitting jaxspread models to RICM contact-area curves."""
