"""Tests of the generic synthesis package (tests.synthesis, so the folder never shadows ``synthesis``)."""
