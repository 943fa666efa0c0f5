"""Forecasters behind one interface: Patch-MLP, linear (Wiener), persistence, oracle."""

from .base import Forecaster

__all__ = ["Forecaster"]
