"""Tests of :mod:`symplatoon.linear`."""
