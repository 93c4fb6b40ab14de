"""Stands in for numba where a test runs a program as if numba were not installed (this folder
first on PYTHONPATH): importing it fails, as importing a missing package does."""

raise ImportError("No module named 'numba' (hidden by tests/tools/without_numba)")
