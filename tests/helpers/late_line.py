"""A twin variant whose test minute gets a spectral line that switches on abruptly, for the adaptation tests."""

import dataclasses

import numpy as np

from predictive_pointing.data import synthetic as syn


def twin_with_late_line(line_hz, onset_s, duration_s=12.0, seed=5, number=3):
    """``(train_xy, test_xy, onset_sample)``: a twin (not the default seed) whose test segment
    ``number`` gets a line at ``line_hz`` from ``onset_s`` on (a hard switch, no ramp)."""
    p = syn.SyntheticParams(seed=seed, n_segments=5, duration_s=duration_s, novel_line_hz=line_hz, novel_line_segments=[number])
    with_line = syn.generate_segment(p, number).xy
    base = syn.generate_segment(dataclasses.replace(p, novel_line_segments=[]), number).xy
    k0 = int(round(onset_s / p.ts_s))
    line = with_line - base
    line[:, :k0] = 0.0
    return syn.generate_segment(p, 0).xy, base + line, k0


def rms(r):
    """RMS about the mean, per row."""
    return np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True)) ** 2, axis=1))
