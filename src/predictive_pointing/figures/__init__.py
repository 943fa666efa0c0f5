"""Figures of the paper and of the predictor comparison, one small function each."""
