"""AGN-lite tests (a package, so test modules can share tests/samples.py)."""
