"""Tests of :mod:`symplatoon.lcc`."""
