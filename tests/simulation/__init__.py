"""Tests of :mod:`symplatoon.simulation`."""
