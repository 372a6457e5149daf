"""Tests of :mod:`symplatoon.traffic`."""
