"""Tests of :mod:`symplatoon.design`."""
