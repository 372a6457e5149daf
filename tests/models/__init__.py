"""Tests of :mod:`symplatoon.models`."""
