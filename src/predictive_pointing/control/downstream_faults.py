"""The sensed loop with sensor faults and the actuator (downstream sensing, ``control/downstream.py``).

Downstream the camera reads the residual ``y = d - G v + n`` (``v``: what the actuator let the
mirror be driven with), so the faults and the limits act inside the loop. :func:`relax_faulted`
closes that loop for ANY causal controller by waveform relaxation on ``(d_hat, valid)``, with a
time-marching fallback where the whole series does not converge; :func:`simulate_per_sample_faulted`
is the explicit per-sample loop it is tested against; :func:`run_faulted_sensed` runs a set of
controllers (each in its own loop, its requirements in its shadow). docs/faults.md, "Downstream
sensing".
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from ..errors import ConfigError, DataError
from .controllers import run_order
from .downstream import (
    ANDERSON_DEPTH,
    SENSING,
    STALL_RATIO,
    STALL_RUNS,
    LoopDivergence,
    ResidualPID,
    SensedResult,
    _check_growth,
    _scale,
    _transitive,
    as_sensed,
    mirrors_equal,
    settle_samples,
    view_loop,
)

_log = logging.getLogger(__name__)

#: the same check in the loop with the actuator / faults (:func:`relax_faulted`): the DAC's rounding, the clamping
#: and a supervisor's trips are discontinuous and slow the mixing (the quick twin's supervisor at a 5 % mirror
#: error: 0.2 x its first residual after 8 runs, converged after 16)
FAULTED_STALL_RUNS = STALL_RUNS  # 16 (it was 2 x 8 before STALL_RUNS became 16)
#: the time-marching fallback of :func:`relax_faulted`: runs per window before it halves, the first window's
#: share of what is left, and the cap on its work (in runs of the whole series, x control.relaxation.max_iter).
#: 40, not 20: the supervisor of the default twin downstream without a readback at a 5 % mirror error marches
#: at a steady ~300 samples a run (its switching decisions resolve one after the other) and had reached 98 %
#: of the minute at 20 x 30 (603 whole runs, 392 s of CPU). A march that will not finish inside the cap is
#: stopped once it has spent MARCH_JUDGE of the cap and its projection (:func:`_march_projection`) passes
#: MARCH_MARGIN x the cap, not at the cap: a heuristic, and a pessimistic one while the windows are wide against
#: the prefix (projected 678 / 855 whole runs where 604 / 612 were needed), hence the margin.
MARCH_RUNS, MARCH_SHRINK, MARCH_WORK, MARCH_JUDGE, MARCH_MARGIN = 8, 8, 40, 0.125, 2.0


def _march_projection(work: float, p0: int, p: int, n: int) -> float:
    """The march's work to reach sample ``n`` (whole-series runs), from the ``work`` it took from ``p0`` to ``p``.

    A run on the first ``end`` samples costs ``end / n``, so at a steady rate of samples reproduced per run
    the work per sample grows with the position: ``dW = k s ds``, hence the rest costs ``work (n^2 - p^2) /
    (p^2 - p0^2)``. ``inf`` before any progress."""
    done = float(p) ** 2 - float(p0) ** 2
    return math.inf if done <= 0 else work * (float(n) ** 2 - float(p) ** 2) / done


def _readback_mask(loop, fmap, n: int):
    """``(n,)`` bool, True where the position readback works (``control.readback`` window and the
    ``readback_dropout`` faults), or ``None`` without a readback."""
    if not loop.mirror_readback:
        return None
    ok = np.ones(n, bool)
    if loop.readback_valid is not None:
        ok &= np.asarray(loop.readback_valid, bool)
    if fmap is not None and fmap.readback is not None:
        ok &= np.asarray(fmap.readback, bool)
    return ok


def _reading(v, s, loop, fmap, rb, residual: bool = False):
    """``(frames, d_hat)`` for the commands the mirror was driven with, ``v (2, k)`` (a prefix is fine).

    Downstream the camera reads ``y = d + n - G v`` (true mirror) and delivers ``fmap.apply(y)``;
    ``d_hat = frames + m_measured`` (``G v + n_r``) where the readback works, else
    ``frames + G_model v``: the controllers know ``v``, what the actuator let through. Upstream
    the camera sits before the mirror: ``frames = fmap.apply(d + n) = d_hat``. ``residual``: the
    input of the PID on the measured residual (:class:`ResidualPID`, run with the model as its
    mirror), ``frames + G_model v``, so that the residual it forms, ``d_hat - G_model v``, is the
    frames themselves (and a held frame holds ``d_hat``, as without a readback): it never uses
    the readback.
    """
    from .feedforward import mirror_filter

    k = v.shape[1]
    s = s[:, :k]
    if loop.sensing == "upstream":
        frames = s if fmap is None else fmap.apply(s)
        return frames, frames
    gv = mirror_filter(v, loop.mirror)
    y = s - gv
    frames = y if fmap is None else fmap.apply(y)
    if residual:
        return frames, frames + (gv if mirrors_equal(loop.mirror, loop.mirror_model) else mirror_filter(v, loop.mirror_model))
    model = gv if mirrors_equal(loop.mirror, loop.mirror_model) else mirror_filter(v, loop.mirror_model)
    if rb is None:
        return frames, frames + model
    meas = gv if loop.readback_noise is None else gv + np.asarray(loop.readback_noise, float)[:, :k]
    return frames, frames + np.where(rb[None, :k], meas, model)


def _validity(frames, d_hat, cam, loop):
    """The frames the controllers may trust: the camera's flag, finite, and the loop's detector
    (stale: repeats of the camera's ``frames``; outliers: jumps of ``d_hat``)."""
    k = frames.shape[1]
    ok = cam[:, :k] & np.isfinite(d_hat)
    if loop.detector is not None:
        ok = loop.detector(d_hat, ok, loop.ts, frames)
    return ok


def _dac_tolerance(loop, rb) -> float:
    """What the DAC's rounding alone can leave in the fixed point: ``q x sum |g - g_model|``.

    With a DAC the command is rounded to steps of ``q``, so the map ``d_hat -> d_hat`` is
    piecewise constant and an iteration can flip one sample's rounding back and forth: each flip
    moves ``d_hat`` by at most ``q x sum |g - g_model|`` (the impulse response of the model error;
    0 where the readback makes ``d_hat`` independent of the commands). The relaxation stops
    within that (measured: 2.9e-5 x std on the quick twin at a 5 % mirror error, above
    ``control.relaxation.tol`` = 1e-5, where the plain iteration kept flipping)."""
    from scipy.signal import lfilter

    from .closed_loop import tf_coefficients

    act = loop.actuator
    if act is None or not act.quantum or loop.sensing == "upstream" or mirrors_equal(loop.mirror, loop.mirror_model):
        return 0.0
    if rb is not None and rb.all():
        return 0.0
    imp = np.zeros(4096)
    imp[0] = 1.0
    (bg, ag), (bm, am) = tf_coefficients(loop.mirror), tf_coefficients(loop.mirror_model)
    return float(act.quantum * np.sum(np.abs(lfilter(bg, ag, imp) - lfilter(bm, am, imp))))


def _faulted_step(controller, requirements, d_hat, valid, view):
    """One run of ``controller`` (its requirements in its shadow) on ``d_hat`` with the frames ``valid``,
    through the view's actuator: :func:`~predictive_pointing.control.controllers.run_faulted`, the
    upstream path's one place for holding, bridging and the actuator."""
    from .controllers import run_faulted

    lp = replace(view, measured=d_hat, valid=valid, detector=None)
    return run_faulted(d_hat, lp, list(requirements) + [controller])[controller.name]


def _faulted_setup(xy, loop, fmap):
    d = np.atleast_2d(np.asarray(xy, dtype=float))
    if loop.measured is not None or loop.valid is not None:
        raise ConfigError("control.sensing / control.noise with sensor faults: the faults act on the sensor's "
                          "reading inside the loop; give them as faults.inject specs (faults.reading_map), not as "
                          "Loop.measured / Loop.valid (docs/faults.md, 'Downstream sensing')")
    noise = loop.noise
    if noise is not None and np.shape(noise) != d.shape:
        raise DataError(f"sensor noise has shape {np.shape(noise)}, the signal {d.shape}")
    s = d if noise is None else d + noise
    act = loop.actuator
    if act is not None and act.centre is None:
        act = act.centred(d)  # the alignment is on the beam, before the loop
    loop = replace(loop, actuator=act)
    cam = np.ones(d.shape, bool) if fmap is None else np.asarray(fmap.valid, bool)
    if fmap is not None and (fmap.src.shape != (d.shape[1],) or cam.shape != d.shape):
        raise DataError(f"faults: reading map of {fmap.src.shape[0]} frames, the signal {d.shape}")
    return d, s, loop, cam, _readback_mask(loop, fmap, d.shape[1])


def _faulted_view(loop, rb, own: bool):
    """The controllers' view (:func:`view_loop`) of a faulted sensed loop: the readback's validity is
    all its dropouts (``control.readback`` and the ``readback_dropout`` faults: ``rb``), so that
    the mirror identification and the adaptive fits know where ``d_hat`` is on the model path
    (``adaptive.learnable``); ``own``: the PID on the measured residual, which runs on the model."""
    view = view_loop(loop)
    if rb is not None:
        view = replace(view, readback_valid=rb)
    if own:
        view = replace(view, mirror=loop.mirror_model)
    return view


def relax_faulted(controller, xy: np.ndarray, loop, requirements: Sequence = (), fmap=None, tol: float | None = None,
                  max_iter: int | None = None, depth: int = ANDERSON_DEPTH, stall_runs: int | None = None,
                  march: bool = True, window: int | None = None, start: tuple | None = None):
    """The sensed loop of ANY causal controller with sensor faults and the actuator, by waveform relaxation.

    The iterate is ``(d_hat, valid)``: the controller runs (:func:`_faulted_step`) on ``d_hat``
    with each invalid frame held, its command ``v`` (after the actuator) gives the reading
    (:func:`_reading`), the camera's faults (``fmap``, :class:`~.faults.ReadingMap`), the validity
    (:func:`_validity`) and the next ``d_hat``. Every step of that map is causal and the mirror
    strictly proper, so the plain iteration is exact on the first ``i`` samples after ``i`` runs
    (the actuator and the detector are nonlinear but causal); Anderson mixing is used while the
    validity does not change and restarted where it does. Converged when the validity reproduces
    itself and ``max |F(d_hat) - d_hat| <= tol x std(d + n)`` plus, with a DAC and the default
    ``tol`` (``control.relaxation.tol``), what its rounding alone can flip (:func:`_dac_tolerance`:
    the answer is then a loop solution to within one DAC step per sample); an explicit ``tol`` is
    met as given. ``stall_runs`` None: :data:`FAULTED_STALL_RUNS`. ``extra['valid']`` holds the frames the
    controller trusted.

    **Time-marching** (``march``, default on): a switching controller whose decisions flip between
    runs (the supervisor without the readback at a mirror error, under an outlier) can leave the
    whole-series iteration without a fixed point in ``max_iter`` runs. Where it stalls or runs out, the
    samples ``F`` already reproduces (to the same tolerance) are frozen: ``F(x)[:q]`` depends on
    ``x[:, :q]`` only (causal, the mirror strictly proper), so they stay reproduced whatever comes
    after. The relaxation then goes on over a window ``[p, end)`` with the controller run on the first
    ``end`` samples only (a run costs ``end / n`` of a whole one: ``work``), freezing every reproduced
    prefix as it goes; a window that converges doubles the next, one that does not in
    :data:`MARCH_RUNS` runs halves it, and windows of at most ``MARCH_RUNS`` samples use the plain step
    (exact on at least one more sample a run), so it ends, at worst in O(n) windows. The answer is
    the loop's causal answer to ``tol``, as where the whole series converges (tested against the
    per-sample loop to 1e-9). ``window``: start marching at once with that width (None: the whole
    series first, which keeps every loop that converged bit-identical). ``start``: ``(x, q, runs)``, march
    on from a whole-series relaxation that ended without a fixed point (:func:`.downstream.relax`'s
    fallback; no faults, detector, actuator or ``window``): ``x (2, n)`` the ``d_hat`` its last run was
    evaluated at, ``q`` the first sample that run did not reproduce, ``runs`` the whole-series runs it
    took (counted in ``iterations`` and ``work``); the first run here checks that prefix again and freezes
    only what this map reproduces (a prefix from another form of ``d_hat`` is not kept).
    Raises :class:`LoopDivergence` on a non-finite command, a residual that grows beyond
    :data:`MAX_GROWTH` x the signal (checked on each converged window), or work beyond
    :data:`MARCH_WORK` x ``max_iter`` whole runs (or, after :data:`MARCH_JUDGE` of that, a projection beyond
    :data:`MARCH_MARGIN` x it: :func:`_march_projection`); ``march=False`` raises where the whole series fails,
    as before. ``SensedResult.iterations`` counts the runs, ``work`` them in whole-series units,
    ``windows`` the windows.
    """
    from .faults import hold_last_valid
    from .feedforward import mirror_filter

    if start is not None and (fmap is not None or loop.detector is not None or loop.actuator is not None
                              or window is not None):
        raise ValueError("relax_faulted: start is relax()'s hand-over (no faults, detector, actuator or window)")
    allow_dac = tol is None  # an explicit tol asks for the fixed point to that accuracy, DAC or not
    tol = loop.relax_tol if tol is None else float(tol)
    max_iter = loop.relax_max_iter if max_iter is None else int(max_iter)
    stall_runs = FAULTED_STALL_RUNS if stall_runs is None else int(stall_runs)
    faulted = " with the actuator / faults" if loop.actuator is not None or loop.detector is not None or fmap is not None \
        else ""  # (the messages)
    d, s, loop, cam, rb = _faulted_setup(xy, loop, fmap)
    own = isinstance(controller, ResidualPID)  # it forms the residual from the frames, never the readback
    view = _faulted_view(loop, rb, own)
    scale = _scale(s)
    dac_tol = _dac_tolerance(loop, None if own else rb) / scale if allow_dac else 0.0
    frames, dh = _reading(np.zeros_like(d), s, loop, fmap, rb, own)
    valid = _validity(frames, dh, cam, loop)
    x = hold_last_valid(dh, valid)
    n = d.shape[1]
    # the window: runs see x[:, :end]; x[:, :p] is frozen (a fixed point to tol: F(x) reproduces it, and
    # F(x)[:p] depends on x[:, :p] only). The first window is the whole series (the relaxation as it was);
    # where that does not converge the march takes over (march=True: the fallback, see the docstring).
    p, end, width, marching = 0, n, n, False
    change, res, v, runs, work, windows = float("inf"), None, None, 0, 0.0, 0
    if start is not None:  # the whole series was relaxed already: march on from its reproduced prefix
        x0, q0, runs = start
        x = np.array(x0, dtype=float, copy=True).reshape(d.shape)
        p, work, windows, marching = min(max(int(q0), 0), n - 1), float(runs), 1, True
        width = max(1, (n - p) // MARCH_SHRINK)
        end = min(n, p + width)
    elif window is not None and int(window) < n:
        end = width = max(int(window), 1)
        marching = True
    work_cap = MARCH_WORK * max(int(max_iter), 1)
    march_from = (p, work) if marching else None  # (sample, work) where the march began
    verify = start is not None
    while True:
        cap = max(int(max_iter), 1) if not marching else MARCH_RUNS
        dep = depth if not marching or width > MARCH_RUNS else 0  # short windows: plain (exact on >= 1 sample a run)
        fs, gs, history, converged, used = [], [], [], False, 0
        while used < cap:
            used += 1
            runs += 1
            work += end / n
            xs, vs = x[:, :end].copy(), valid[:, :end].copy()
            res = _faulted_step(controller, requirements, xs, vs, view)
            v = np.asarray(res.command, dtype=float)
            if not np.all(np.isfinite(v)):
                raise LoopDivergence(f"controller {controller.name!r}: non-finite command in downstream iteration {runs}")
            frames, dh = _reading(v, s, loop, fmap, rb, own)
            valid_new = _validity(frames, dh, cam, loop)
            g = hold_last_valid(dh, valid_new)
            f = g - xs
            lo = 0 if verify else p  # start's first run checks the prefix it was handed too
            bad = ~(np.abs(f[:, lo:]) / scale <= tol + dac_tol).all(axis=0) | (valid_new[:, lo:] != vs[:, lo:]).any(axis=0)
            q = lo + (int(np.argmax(bad)) if bad.any() else end - lo)  # the first sample F does not reproduce
            if verify:
                verify = False
                p = min(p, q)  # a prefix this map does not reproduce (another form of d_hat) is not frozen
            change = float(np.max(np.abs(f))) / scale
            same = bool(np.array_equal(valid_new, vs))
            if q == end:
                converged = True
                break
            if marching and q > p:  # freeze the reproduced samples: the mixing goes on behind them
                fs = [h.reshape(d.shape[0], -1)[:, q - p:].ravel() for h in fs]
                gs = [h.reshape(d.shape[0], -1)[:, q - p:].ravel() for h in gs]
                p = q
            if used == cap:  # x stays the iterate F was evaluated at (its reproduced prefix may be frozen)
                break
            if not same:  # the detector changed its mind: restart the mixing from the plain step
                valid[:, p:end] = valid_new[:, p:]
                x[:, p:end] = g[:, p:]
                fs, gs, history = [], [], []
                continue
            history.append(change)
            if 0 < stall_runs <= len(history) and change > STALL_RATIO * history[0] and not marching:
                if not march:
                    raise LoopDivergence(
                        f"controller {controller.name!r}: the downstream loop through d_hat does not contract with the "
                        f"actuator / faults (fixed-point residual {history[0]:.2e} -> {change:.2e} x std(signal) in "
                        f"{runs} runs)")
                break
            valid[:, p:end] = valid_new[:, p:]
            x[:, p:end] = g[:, p:]
            if dep > 0:
                fs.append(f[:, p:].ravel())
                gs.append(g[:, p:].ravel())
                if len(fs) > dep + 1:
                    fs.pop(0)
                    gs.pop(0)
                if len(fs) > 1:
                    dF = np.diff(np.array(fs), axis=0).T
                    dG = np.diff(np.array(gs), axis=0).T
                    gamma = np.linalg.lstsq(dF, fs[-1], rcond=None)[0]
                    x[:, p:end] = (gs[-1] - dG @ gamma).reshape(d.shape[0], end - p)
        windows += 1
        _log.debug("relax_faulted %s: window %d up to sample %d of %d %s in %d runs (change %.2e, reproduced up to %d, "
                   "tol %.2e + DAC %.2e)", controller.name, windows, end, n, "converged" if converged else "not converged",
                   used, change, q, tol, dac_tol)
        if converged:
            p = end
            if end == n:
                break
            _check_growth(controller.name, d[:, :end], mirror_filter(v, loop.mirror))
            width *= 2  # a window that converged: the next one twice as wide
        else:
            if not march:
                raise LoopDivergence(
                    f"controller {controller.name!r}: the downstream loop with the actuator / faults did not converge "
                    f"in control.relaxation.max_iter={max_iter} runs (last residual {change:.2e} > tol {tol:g}, or "
                    f"the detector's flags kept changing)")
            p = max(p, q)  # x[:, :q] is reproduced by F (the iterate it was evaluated at): frozen
            width = max(1, (end - p) // MARCH_SHRINK if not marching else width // 2)
            marching = True
        if marching and march_from is None:  # the whole series did not converge: the march starts here
            march_from = (p, work)
        if march_from is not None and work - march_from[1] >= MARCH_JUDGE * work_cap:
            rest = _march_projection(work - march_from[1], march_from[0], p, n)
            if work + rest > MARCH_MARGIN * work_cap:
                raise LoopDivergence(
                    f"controller {controller.name!r}: the downstream loop{faulted} would not converge in time: the "
                    f"time-marching relaxation reached sample {p} of {n} in {runs} runs ({work:.0f} runs of the whole "
                    f"series); at its rate the rest would take {rest:.0f} more, beyond {MARCH_MARGIN:g} x the cap of "
                    f"{MARCH_WORK:g} x control.relaxation.max_iter={max_iter}")
        if work > work_cap:
            raise LoopDivergence(
                f"controller {controller.name!r}: the downstream loop{faulted} did not converge: the time-marching "
                f"relaxation reached sample {p} of {n} in {runs} runs ({work:.0f} runs of the whole series, the cap is {MARCH_WORK:g} x control.relaxation.max_iter={max_iter})")
        end = min(n, p + width)
    if windows > 1:
        _log.info("relax_faulted %s: %s; marched in %d windows, %d runs (%.1f runs of the whole series)", controller.name,
                  "the whole series did not converge" if start is not None or window is None or int(window) >= n
                  else "time-marching from the start", windows, runs, work)
    m = mirror_filter(v, loop.mirror)
    _check_growth(controller.name, d, m)
    extra = {**res.extra, "valid": valid.astype(float)}
    return SensedResult(command=v, mirror=m, reference=res.reference, events=res.events, extra=extra,
                        iterations=runs, converged=True, change=change, work=work, windows=windows)


def run_faulted_sensed(xy: np.ndarray, loop, controllers: Sequence, fmap=None) -> dict:
    """Every controller (name -> Result, run order) in the sensed loop with the actuator and sensor faults.

    ``xy`` is the true beam ``d`` (with a ``step`` fault: :func:`~.faults.inject`'s ``truth``),
    ``fmap`` the camera's faults (:func:`~.faults.reading_map`, or None), ``loop.detector`` the
    controllers' detector, ``loop.actuator`` the mirror's limits (centred on ``d`` where not yet).
    Each controller drives its own loop (:func:`relax_faulted`), its requirements in its shadow;
    downstream the traditional PID is the PID on the measured residual (:func:`as_sensed`).
    """
    if loop.sensing not in SENSING:
        raise ConfigError(f"control.sensing: expected one of {', '.join(SENSING)}, got {loop.sensing!r}")
    order = run_order([as_sensed(c, loop) for c in controllers])
    by_name = {c.name: c for c in order}
    d = np.atleast_2d(np.asarray(xy, dtype=float))
    if loop.actuator is not None and loop.actuator.centre is None:
        loop = replace(loop, actuator=loop.actuator.centred(d))
    return {c.name: relax_faulted(c, d, loop, _transitive(c, by_name), fmap) for c in order}


def simulate_faulted_sensed(xy: np.ndarray, loop, controllers: Sequence, fmap=None):
    """:func:`run_faulted_sensed` as a :class:`~.controllers.SegmentSimulation` (``valid_from`` as
    :func:`~.controllers.simulate_controllers` counts it)."""
    from .controllers import SETTLE_TOL, SegmentSimulation

    n = np.shape(xy)[1]
    settle = loop.servo.settling_samples(SETTLE_TOL, cap=max(n // 10, 1))
    if loop.sensing == "downstream":
        settle = max(settle, settle_samples(loop, SETTLE_TOL, cap=max(n // 10, 1)))
    warmup = max([c.warmup for c in controllers] + [0])
    valid_from = int(warmup) + max(0, -loop.timing.lead) + settle
    if valid_from >= n - 1:
        raise DataError(f"segment of {n} samples: valid_from={valid_from} (warmup {warmup} + settle {settle}) leaves none")
    return SegmentSimulation(results=run_faulted_sensed(xy, loop, controllers, fmap), valid_from=valid_from,
                             settle=settle)


def simulate_per_sample_faulted(controller, xy: np.ndarray, loop, requirements: Sequence = (), fmap=None,
                                min_len: int = 0):
    """Reference implementation of :func:`relax_faulted`: one controller run per sample (O(n^2); tests only).

    At each ``k``: the reading of frame ``k`` from the commands ``v[:k]`` (the mirror strictly
    proper; frame 0 from the steady start), the camera's faults, the detector on the frames so far,
    then ``v[k]`` = the controller's command at ``k`` through the actuator on ``d_hat[:k+1]``
    (``min_len``: on at least that many samples, ``d_hat[:k+1]`` and its flags continued by frame
    ``k`` held: a causal controller's command at ``k`` does not see them; for controllers that
    refuse a series of a sample or two). Returns ``(m, v, valid)``.
    """
    from .feedforward import mirror_filter

    d, s, loop, cam, rb = _faulted_setup(xy, loop, fmap)
    own = isinstance(controller, ResidualPID)
    view = _faulted_view(loop, rb, own)
    n = d.shape[1]
    v = np.zeros_like(d)
    valid = np.zeros(d.shape, bool)
    for k in range(n):
        trial = v[:, : k + 1].copy()
        trial[:, k] = v[:, k - 1] if k else 0.0
        if k == 0:  # frame 0: the mirror at rest where the loop starts, y + G v = d + n whatever v[0] is
            frames, dh = _reading(np.zeros((d.shape[0], 1)), s, loop, fmap, rb, own)
        else:
            frames, dh = _reading(trial, s, loop, fmap, rb, own)
        ok = _validity(frames, dh, cam, loop)
        valid[:, k] = ok[:, k]
        if k + 1 < min_len:  # (the held continuation is after k: causal commands at k do not depend on it)
            dh = np.concatenate([dh, np.repeat(dh[:, -1:], min_len - k - 1, axis=1)], axis=1)
            ok = np.concatenate([ok, np.repeat(ok[:, -1:], min_len - k - 1, axis=1)], axis=1)
        v[:, k] = np.asarray(_faulted_step(controller, requirements, dh, ok, view).command)[:, k]
    return mirror_filter(v, loop.mirror), v, valid
