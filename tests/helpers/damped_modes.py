"""A small synthetic disturbance for controller tests: noise-driven damped modes per axis."""

import numpy as np
from scipy.signal import lfilter

#: the PHELIX sample period the controller tests use
TS = 0.244e-3


def modes(n, seed, freqs=(23.0, 41.0, 88.0), offset=(3.0, -1.0), ts=TS):
    """Sum of noise-driven damped modes (damping 2 %) per axis, each scaled to unit std, plus
    2 % white sensor noise and an offset: ``(2, n)``."""
    rng = np.random.default_rng(seed)
    out = np.zeros((2, n))
    for f in freqs:
        r, th = np.exp(-2 * np.pi * f * 0.02 * ts), 2 * np.pi * f * ts
        y = lfilter([1.0], [1.0, -2 * r * np.cos(th), r * r], rng.normal(size=(2, n)), axis=1)
        out += y / y.std(axis=1, keepdims=True)
    return out + 0.02 * rng.normal(size=(2, n)) + np.asarray(offset)[:, None]
