"""Tests of :mod:`symplatoon.criterion`."""
