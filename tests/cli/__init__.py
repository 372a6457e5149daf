"""Tests of the command line, :mod:`symplatoon.cli`."""
