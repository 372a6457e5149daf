"""Tests of :mod:`symplatoon.optimal`."""
