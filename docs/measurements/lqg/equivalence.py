"""Is the LQG the feedforward in disguise? Compare the two commands' filters on the default twin.

Both are linear, causal with dead time L, and minimise the residual variance d - G u: the
feedforward by least squares of a 64-tap FIR on the training minute directly, the LQG through a
parametric model (lines + AR background) and two Riccati equations. If the model were the
process, both would be the same Wiener filter (the FIR truncated at 64 taps). Printed: the
LQG's impulse response from d[k - L] to u[k] against the FIR's taps, the residual transfer
|1 - G z^-L K| of both at the training minute's lines, and the RMS gains on a test minute.

    nice -n 10 python docs/measurements/lqg/equivalence.py  > docs/measurements/lqg/equivalence.txt
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.signal import freqz, sosfilt, sosfreqz  # noqa: E402

from predictive_pointing.control import lqg  # noqa: E402
from predictive_pointing.control.closed_loop import tf_coefficients  # noqa: E402
from predictive_pointing.control.feedforward import fit_feedforward, mirror_filter  # noqa: E402
from predictive_pointing.control.mirror import mirror_tf  # noqa: E402
from predictive_pointing.control.timing import TimingModel  # noqa: E402
from predictive_pointing.data.synthetic import SyntheticParams, generate_segment  # noqa: E402


def rms(r):
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


params = SyntheticParams(n_segments=3, novel_line_segments=[])
train, test = generate_segment(params, 0), generate_segment(params, 1)
ts = train.ts
L = TimingModel(ts).latency_samples
G = mirror_tf(200.0, 0.35, ts)
ff = fit_feedforward(train.xy, G, L, 64, 1e-6)
d = lqg.design(train.xy, ts, L, G)
bg, ag = tf_coefficients(G)
print(f"default twin, train {train.segment_id}, test {test.segment_id}, L = {L}, ts = {ts * 1e3:.3f} ms")
for i, axis in enumerate("xy"):
    ax = d.axes[i]
    imp = np.zeros(4096)
    imp[0] = 1.0
    k_imp = sosfilt(ax.sos, imp)
    h = ff.h[i]
    print(f"\naxis {axis}: {len(ax.model.modes)} lines at "
          + ", ".join(f"{m.f_hz:.1f} Hz (zeta {m.zeta:.3f})" for m in sorted(ax.model.modes, key=lambda m: m.f_hz)))
    print(f"  impulse response d[k-L] -> u: LQG first 8 {np.round(k_imp[:8], 3).tolist()}")
    print(f"                                FIR first 8 {np.round(h[:8], 3).tolist()}")
    print(f"  ||LQG[:64] - FIR|| / ||FIR|| = {np.linalg.norm(k_imp[:64] - h) / np.linalg.norm(h):.3f}; "
          f"LQG energy beyond 64 taps: {np.sum(k_imp[64:] ** 2) / np.sum(k_imp ** 2):.3%}")
    f = np.array(sorted(m.f_hz for m in ax.model.modes))
    w = 2 * np.pi * f * ts
    _, Kw = sosfreqz(ax.sos, worN=w)
    _, Hw = freqz(h, 1, worN=w)
    _, Gw = freqz(bg, ag, worN=w)
    delay = np.exp(-1j * w * L)
    rk, rh = np.abs(1 - Gw * delay * Kw), np.abs(1 - Gw * delay * Hw)
    print("  |1 - G z^-L K| at the lines, LQG / FIR: "
          + ", ".join(f"{fi:.1f} Hz {a:.3f}/{b:.3f}" for fi, a, b in zip(f, rk, rh)))
g_ff = rms(ff.residual(test.xy, G)[:, 2000:]) / rms(test.xy[:, 2000:])
g_lqg = rms((test.xy - mirror_filter(d.command(test.xy), G))[:, 2000:]) / rms(test.xy[:, 2000:])
g_tr = rms(ff.residual(train.xy, G)[:, 2000:]) / rms(train.xy[:, 2000:])
g_ltr = rms((train.xy - mirror_filter(d.command(train.xy), G))[:, 2000:]) / rms(train.xy[:, 2000:])
print(f"\nRMS gain, training minute: FIR {np.round(g_tr, 4).tolist()}, LQG {np.round(g_ltr, 4).tolist()}")
print(f"RMS gain, test minute:     FIR {np.round(g_ff, 4).tolist()}, LQG {np.round(g_lqg, 4).tolist()}")
