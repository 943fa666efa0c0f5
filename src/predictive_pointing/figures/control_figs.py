"""Mirror step response (the workflow figure's inset) and the open-loop Bode plot."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from . import style
from ._common import color


def plot_mirror_step(t, y, stem: str | os.PathLike, f_hz: float | None = None,
                     zeta: float | None = None, synthetic: bool = False) -> list[Path]:
    """Unit-step response of the tip-tilt mirror model, overshoot and 2 % settling marked."""
    style.apply_style()
    import matplotlib.pyplot as plt

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    fig, ax = plt.subplots(figsize=(style.COLUMN_W, 2.3))
    ax.step(t * 1e3, y, where="post", color=color("raw"), label="mirror position")
    ax.axhline(1.0, color="k", lw=0.7, ls="--", label="command (unit step)")
    final = y[-1] if len(y) else 1.0
    overshoot = (np.max(y) - final) / final * 100 if final else np.nan
    outside = np.nonzero(np.abs(y - final) > 0.02 * abs(final))[0]
    if len(outside) and outside[-1] + 1 < len(t):
        t_s = t[outside[-1] + 1]
        ax.axvline(t_s * 1e3, color="#7f7f7f", lw=0.7, ls=":")
        ax.annotate(f"2 % settling {t_s * 1e3:.1f} ms", (t_s * 1e3, 0.25), xytext=(4, 0),
                    textcoords="offset points", fontsize=7)
    title = "Mirror step response"
    if f_hz is not None and zeta is not None:
        title += f" (f = {f_hz:g} Hz, ζ = {zeta:g})"
    ax.set_title(title)
    ax.text(0.98, 0.05, f"overshoot {overshoot:.0f} %", transform=ax.transAxes, ha="right",
            va="bottom", fontsize=7)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("position (normalised)")
    ax.set_xlim(t[0] * 1e3, t[-1] * 1e3)
    ax.legend(loc="center right")
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)


def bode_data(sys, f_hz: np.ndarray):
    """Magnitude (dB) and unwrapped phase (deg) of ``sys`` at ``f_hz``."""
    import control as ct

    resp = ct.frequency_response(sys, 2 * np.pi * np.asarray(f_hz, dtype=float))
    mag = np.squeeze(np.asarray(resp.magnitude))
    phase = np.squeeze(np.unwrap(np.asarray(resp.phase)))
    return 20 * np.log10(np.maximum(mag, 1e-300)), np.degrees(phase)


def plot_bode(mirror, pid, stem: str | os.PathLike, ts: float, fmin_hz: float = 1.0,
              synthetic: bool = False) -> list[Path]:
    """Open-loop Bode plot of the mirror G, the PID C and C·G, with gain/phase margins.

    ``mirror`` and ``pid`` are python-control (discrete, sample time ``ts``) transfer
    functions; frequencies run to Nyquist.
    """
    style.apply_style()
    import control as ct
    import matplotlib.pyplot as plt

    fny = 0.5 / ts
    f = np.logspace(np.log10(fmin_hz), np.log10(fny * 0.999), 800)
    loop = pid * mirror
    curves = {"mirror G": (mirror, color("raw"), "-"), "PID C": (pid, color("traditional"), "-"),
              "open loop C·G": (loop, "k", "-")}
    fig, (am, ap) = plt.subplots(2, 1, sharex=True, figsize=(style.COLUMN_W * 1.3, 3.6))
    for name, (sys, c, ls) in curves.items():
        mag, ph = bode_data(sys, f)
        lw = 1.4 if name.startswith("open") else 1.0
        am.semilogx(f, mag, color=c, ls=ls, lw=lw, label=name)
        ap.semilogx(f, ph, color=c, ls=ls, lw=lw, label=name)
    am.axhline(0, color="#7f7f7f", lw=0.6)
    ap.axhline(-180, color="#7f7f7f", lw=0.6)
    with warnings.catch_warnings():  # python-control falls back to 'frd' for discrete loops
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, _sm, wpc, wgc, _wms = ct.stability_margins(loop)
    text = []
    if np.isfinite(wgc) and wgc > 0:
        fgc = wgc / (2 * np.pi)
        am.axvline(fgc, color=color("patchmlp"), ls=":", lw=0.8)
        ap.axvline(fgc, color=color("patchmlp"), ls=":", lw=0.8)
        text.append(f"PM = {pm:.1f}° at {fgc:.1f} Hz")
    if np.isfinite(wpc) and wpc > 0 and np.isfinite(gm):
        fpc = wpc / (2 * np.pi)
        am.axvline(fpc, color=color("feedforward"), ls=":", lw=0.8)
        ap.axvline(fpc, color=color("feedforward"), ls=":", lw=0.8)
        text.append(f"GM = {20 * np.log10(gm):.1f} dB at {fpc:.1f} Hz")
    if text:
        am.text(0.02, 0.04, "\n".join(text), transform=am.transAxes, fontsize=7, va="bottom",
                bbox=dict(boxstyle="round", fc="white", ec="#cccccc", alpha=0.9))
    am.set_ylabel("magnitude (dB)")
    ap.set_ylabel("phase (deg)")
    ap.set_xlabel("frequency (Hz)")
    fig.subplots_adjust(bottom=0.14)
    ap.set_xlim(f[0], f[-1])
    ap.legend(loc="lower left")
    am.set_title("Open-loop Bode plot: mirror and PID")
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)
