"""The symplatoon test suite (a package, so it collects from any folder: see tests/conftest.py)."""
