"""Real-time streaming Patch-MLP: one sample in, one forecast out, exact.

The front end of the Patch-MLP is a bank of ``H1`` two-channel FIR filters of ``N`` taps
(:func:`fir.effective_filters`), so the first pre-activation after sample ``t`` is

    h[t] = b + sum_{k=0}^{N-1} W_k x[t - k],      W_k = A[:, :, N - 1 - k]  (H1 x C)

The plain way computes this as one ``H1 x C N`` matrix-vector product per sample (8 MB
of weights streamed from memory each time, ~4 Mflop). :class:`StreamingPredictor` uses
the zero-latency non-uniformly partitioned convolution of real-time audio (Gardner 1995):

* taps ``[0, D)`` (``D = direct_taps``, the newest samples) directly, on the critical
  path: one ``H1 x C D`` matrix-vector product with weights in cache;
* taps ``[D, N)`` in levels ``[lo, hi)`` of doubling length, each with a block size
  ``Bs = lo // 2``: the level's contribution to the ``Bs`` outputs ``t0 .. t0+Bs-1``
  needs samples up to ``t0 + Bs - 1 - lo <= t0 - Bs - 1`` only, so it is computed ahead
  of time, spread evenly over the ``Bs + 1`` idle periods before ``t0``
  (:meth:`StreamingPredictor.background`), by matrix multiply (short levels) or FFT
  (long ones; rows in groups so that no single idle period carries a whole block), and
  accumulated into a ring of future pre-activations;
* then bias, ReLU and the small layers ``model.mlp[2:]`` (numpy float32, preallocated).

So the latency (time in :meth:`push`) is that of the direct part and the small MLP,
and the compute per sample (push + background) is about a tenth of the plain way's.
The forecasts equal the batch path's within float32 rounding.

An invalid frame (``push(x, y, valid=False)``, or a NaN / Inf value: a dropped frame, a
blackout) never enters the window: it is replaced by the predictor's own forecast of that
sample (made ``horizon`` samples earlier), or, where there is none, by the last valid frame
(:class:`_FrameGuard`), so the window stays aligned in time and free of NaN.

:class:`PlainStreamingPredictor` is the reference: the same API with the plain
per-sample matrix-vector product (numpy or torch).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

from .patch_mlp import MinMaxScaler, PatchMLP

#: multiply-adds per matrix-multiply task: about the cost of one FFT task (~40 us on one core)
MATMUL_TASK_MACS = 700_000
#: background work rate = this x the average rate the levels need (tasks per sample); the
#: even-pace rule of ``background`` covers the rest (1.0 measured best: more slack runs
#: two tasks on more samples; docs/measurements/streaming_schedule.md)
DEFAULT_RATE_MARGIN = 1.0


def limit_blas_threads(n: int = 1) -> list[str]:
    """Set the thread count of every OpenBLAS loaded in this process (numpy's, scipy's).

    Per-sample matrix-vector products are ~10 us jobs: a multi-threaded BLAS on a busy
    machine makes them 10x slower. Returns the libraries that were set (best effort;
    Linux only; threadpoolctl does the same where installed).
    """
    import ctypes

    done = []
    try:
        with open("/proc/self/maps") as fh:
            libs = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ln.rstrip().endswith(".so")})
    except OSError:
        return done
    names = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
             "openblas_set_num_threads64_", "openblas_set_num_threads")
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in names:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(int(n))
                done.append(path)
                break
    return done


def _numpy_layers(model: PatchMLP) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """``A (H1, C, N)``, ``b (H1,)`` and the later Linear layers as float32 numpy arrays, dead units
    left out (:func:`fast_infer.live_units`: the least-squares warm start keeps 4 of 512 filters)."""
    import torch
    from torch import nn

    from . import fir
    from .fast_infer import live_tail, live_units

    with torch.no_grad():
        a, b = fir.effective_filters(model)
        live = live_units(model)
        a = a.detach()[live[0]].cpu().numpy().astype(np.float32)
        b = b.detach()[live[0]].cpu().numpy().astype(np.float32)
        layers = []
        for layer in live_tail(model, live):
            if isinstance(layer, nn.Linear):
                layers.append(
                    (
                        np.ascontiguousarray(layer.weight.detach().cpu().numpy(), dtype=np.float32),
                        np.ascontiguousarray(layer.bias.detach().cpu().numpy(), dtype=np.float32),
                    )
                )
            elif not isinstance(layer, nn.ReLU):
                raise TypeError(f"streaming supports Linear/ReLU layers only, got {type(layer).__name__}")
    return a, b, layers


class _MLPTail:
    """``ReLU(h) -> Linear -> ReLU -> ... -> Linear`` in numpy with preallocated buffers."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]]):
        self.layers = layers
        self.bufs = [np.empty(w.shape[0], dtype=np.float32) for w, _ in layers]

    def __call__(self, h: np.ndarray) -> np.ndarray:
        """``h`` (pre-activation incl. bias) is modified in place; returns the last buffer."""
        np.maximum(h, 0.0, out=h)
        z = h
        last = len(self.layers) - 1
        for i, ((w, bias), out) in enumerate(zip(self.layers, self.bufs)):
            np.dot(w, z, out=out)
            out += bias
            if i < last:
                np.maximum(out, 0.0, out=out)
            z = out
        return z


class _Level:
    """Taps ``[lo, hi)`` of the filter bank, computed in blocks of ``bs`` outputs ahead of time.

    A block is split into tasks of about equal cost (one unit of background work each):
    for FFT levels the input transform, then groups of filters; for matrix-multiply levels
    groups of filters of about :data:`MATMUL_TASK_MACS` multiply-adds each.
    """

    def __init__(self, a: np.ndarray, lo: int, hi: int, bs: int, use_fft: bool, rows: int):
        h1, c, n = a.shape
        self.lo, self.hi, self.bs = lo, hi, bs
        self.length = hi - lo
        self.span = self.length + bs - 1  # input samples per block
        self.slots = lo - bs + 1  # idle periods between input complete and first output due
        self.use_fft = use_fft
        # correlation form: out[:, j] = sum_c sum_m F[:, c, m] u[c, j + m], u = x[t0-hi+1 ...]
        f = a[:, :, n - hi : n - lo]  # (H1, C, L)
        if use_fft:
            self.nfft = scipy.fft.next_fast_len(self.span, real=True)
            spec = scipy.fft.rfft(f, n=self.nfft, axis=-1).conj()  # (H1, C, F)
            # fewer filters per task for long FFTs: every task costs about the same
            rows = max(1, min(rows, round(rows * 256 / self.nfft)))
            groups = max(1, min(math.ceil(h1 / rows), self.slots - 1))
            bounds = np.linspace(0, h1, groups + 1).round().astype(int)
            self.groups = list(zip(bounds[:-1], bounds[1:]))
            # per group and channel (F, rows): the inverse FFT along axis 0 gives (time, rows)
            self.spec = [
                [np.ascontiguousarray(spec[g0:g1, ci].T, dtype=np.complex64) for ci in range(c)]
                for g0, g1 in self.groups
            ]
            self.n_tasks = 1 + len(self.groups)  # input FFT, then one task per group
        else:
            macs = bs * self.length * c * h1
            groups = max(1, min(h1, round(macs / MATMUL_TASK_MACS), self.slots))
            bounds = np.linspace(0, h1, groups + 1).round().astype(int)
            self.groups = list(zip(bounds[:-1], bounds[1:]))
            # per group (L*C, cols) with element [m*C + c, o] = F[o, c, m], matching rows u[j+m, c]
            wt = f.transpose(2, 1, 0).reshape(self.length * c, h1)
            self.wt = [np.ascontiguousarray(wt[:, g0:g1], dtype=np.float32) for g0, g1 in self.groups]
            self.n_tasks = len(self.groups)  # the first one also builds the input matrix


class _Job:
    __slots__ = ("level", "t0", "deadline", "done", "u_f")

    def __init__(self, level: _Level, t0: int, deadline: int):
        self.level, self.t0, self.deadline, self.done, self.u_f = level, t0, deadline, 0, None


class _FrameGuard:
    """``push(x, y, valid=True)``: an invalid or non-finite frame is replaced by this predictor's
    forecast of it, else by the last valid frame (the middle of the training range before any),
    before it enters the window (see the module docstring)."""

    def _guard_reset(self) -> None:
        k = self.horizon + 1
        self._last_xy = None
        self._fc_t = [-1] * k  # the sample each remembered forecast is for
        self._fc = [None] * k

    def push(self, x: float, y: float, valid: bool = True) -> np.ndarray:
        """Take one sample (physical units); return the forecast ``(2,)`` of ``t + horizon``."""
        t = self._t + 1
        k = self.horizon + 1
        if valid and math.isfinite(x) and math.isfinite(y):
            self._last_xy = (x, y)
        else:
            slot = t % k
            if self._fc_t[slot] == t:
                x, y = self._fc[slot]
            elif self._last_xy is not None:
                x, y = self._last_xy
            else:
                x, y = (self.lo_scale + self.span_scale / 2).tolist()
        z = self._push(x, y)
        if math.isfinite(z[0]) and math.isfinite(z[1]):
            slot = (t + self.horizon) % k
            self._fc_t[slot], self._fc[slot] = t + self.horizon, (float(z[0]), float(z[1]))
        return z


class StreamingPredictor(_FrameGuard):
    """Exact zero-latency streaming Patch-MLP forecaster (see the module docstring).

    Parameters
    ----------
    model : the trained :class:`PatchMLP` (a snapshot of its weights is taken)
    scaler : the training segment's :class:`MinMaxScaler`
    horizon : forecast offset in samples (must be the model's; kept for clarity)
    direct_taps : newest taps computed on the critical path (>= 1)
    fft_from : levels with block size >= this use FFT, shorter ones a matrix multiply
    rows : filters per FFT task (a task is one unit of background work)
    rate_margin : background tasks run per sample, as a multiple (>= 1) of the average
        the levels need; more slack keeps fewer tasks pending, less spreads them thinner

    Use: ``f = sp.push(x, y)`` when a sample arrives (the forecast of the sample
    ``horizon`` steps later, physical units, NaN until a full window has arrived), then
    ``sp.background()`` in the idle time before the next one. If ``background`` is not
    called, the next ``push`` does its work first (still exact, but slower).
    """

    def __init__(
        self,
        model: PatchMLP,
        scaler: MinMaxScaler,
        horizon: int | None = None,
        direct_taps: int = 16,
        fft_from: int = 64,
        rows: int = 32,
        rate_margin: float = DEFAULT_RATE_MARGIN,
    ):
        cfg = model.cfg
        if horizon is not None and int(horizon) != cfg.horizon:
            raise ValueError(f"horizon {horizon} differs from the model's ({cfg.horizon})")
        self.horizon = cfg.horizon
        self.n_taps = n = cfg.window
        self.channels = c = cfg.channels
        if int(direct_taps) < 1:
            raise ValueError(f"direct_taps must be >= 1, got {direct_taps}")
        self.direct_taps = d = min(int(direct_taps), n)
        a, b, layers = _numpy_layers(model)
        self.h1 = h1 = a.shape[0]
        self.bias = b
        self.tail = _MLPTail(layers)
        # direct part: (H1, D*C), element [o, d*C + c] = A[o, c, N-D+d]: rows buf[t-D+1 .. t]
        self.w_direct = np.ascontiguousarray(a[:, :, n - d :].transpose(0, 2, 1).reshape(h1, d * c))
        self.levels: list[_Level] = []
        lo = d
        while lo < n:
            bs = max(1, lo // 2)
            hi = min(n, 2 * lo)
            self.levels.append(_Level(a, lo, hi, bs, use_fft=bs >= fft_from, rows=rows))
            lo = hi
        self.max_span = max([lv.span for lv in self.levels], default=0)
        if not float(rate_margin) >= 1.0:
            raise ValueError(f"rate_margin must be >= 1, got {rate_margin}")
        #: background tasks per sample: the levels' average need x rate_margin
        self.rate = float(rate_margin) * sum(lv.n_tasks / lv.bs for lv in self.levels)
        self.lo_scale = scaler.lo.astype(np.float64)
        self.span_scale = (scaler.hi - scaler.lo).astype(np.float64)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all samples (start a new series)."""
        n, c = self.n_taps, self.channels
        self._keep = n + self.max_span + 2  # history rows that must survive a shift
        self._cap = max(4 * n, 2 * self._keep, 1024)
        self._buf = np.zeros((self._cap, c), dtype=np.float32)  # rows = samples, zeros = "before start"
        self._base = -self._keep  # sample s lives in row s - base
        self._ring = 1 << (n + self.max_span + 2).bit_length()
        self._acc = np.zeros((self._ring, self.h1), dtype=np.float32)  # future pre-activations
        self._h = np.empty(self.h1, dtype=np.float32)
        self._t = -1  # index of the last pushed sample
        self._bg_due = False
        self._jobs: list[_Job] = []
        self._credit = 0.0
        self._nan = np.full(c, np.nan)
        self._guard_reset()

    # ----------------------------------------------------------- critical path
    def _push(self, x: float, y: float) -> np.ndarray:
        if self._bg_due:
            self.background()
        t = self._t = self._t + 1
        row = t - self._base
        if row >= self._cap:
            self._shift()
            row = t - self._base
        buf = self._buf
        buf[row, 0] = (x - self.lo_scale[0]) / self.span_scale[0]
        buf[row, 1] = (y - self.lo_scale[1]) / self.span_scale[1]
        self._bg_due = True
        slot = t & (self._ring - 1)
        acc = self._acc[slot]
        if t < self.n_taps - 1:
            acc[:] = 0.0
            return self._nan.copy()
        h = self._h
        np.dot(self.w_direct, buf[row - self.direct_taps + 1 : row + 1].reshape(-1), out=h)
        h += acc
        h += self.bias
        acc[:] = 0.0
        z = self.tail(h)
        return z * self.span_scale + self.lo_scale

    def _shift(self) -> None:
        keep = self._keep
        self._buf[:keep] = self._buf[self._cap - keep :]
        self._base += self._cap - keep

    # ------------------------------------------------------------- idle time
    def background(self) -> None:
        """Deferred work for the idle time before the next sample (ahead-of-time tap blocks).

        Earliest deadline first at a steady rate: each call earns ``rate`` tasks of credit
        and runs that many (whole ones) from the job due first, but never fewer than every
        pending job needs to meet its deadline at an even pace. Without the steady rate the
        blocks of all levels would start on the same sample (their block sizes are powers of
        two) and pile up there.
        """
        if not self._bg_due:
            return
        self._bg_due = False
        s = self._t
        n = self.n_taps
        jobs = self._jobs
        for lv in self.levels:
            t0 = s + 1 + lv.lo - lv.bs  # block whose last input sample is s
            if t0 >= 0 and t0 % lv.bs == 0 and t0 + lv.bs - 1 >= n - 1:
                jobs.append(_Job(lv, t0, t0 - 1))
        if not jobs:
            self._credit = 0.0
            return
        jobs.sort(key=lambda j: j.deadline)
        # fewest tasks now that keeps every deadline at an even pace from here on
        need, left = 0, 0
        for job in jobs:
            left += job.level.n_tasks - job.done
            need = max(need, math.ceil(left / max(1, job.deadline - s + 1)))
        self._credit = min(self._credit + self.rate, self.rate + 1.0)
        k = max(need, int(self._credit))
        self._credit = max(0.0, self._credit - k)
        while k > 0 and jobs:
            job = jobs[0]
            self._task(job)
            k -= 1
            if job.done == job.level.n_tasks:
                jobs.pop(0)

    def _task(self, job: _Job) -> None:
        lv = job.level
        t0 = job.t0
        if lv.use_fft and job.done == 0:
            job.u_f = scipy.fft.rfft(self._block_input(job), n=lv.nfft, axis=0).T.copy()[:, :, None]  # (C, F, 1)
        elif lv.use_fft:
            gi = job.done - 1
            g0, g1 = lv.groups[gi]
            spec, uf = lv.spec[gi], job.u_f
            prod = spec[0] * uf[0]  # (F, rows)
            for ci in range(1, self.channels):
                prod += spec[ci] * uf[ci]
            out = scipy.fft.irfft(prod, n=lv.nfft, axis=0)[: lv.bs]  # (bs, rows)
            self._add(t0, g0, g1, out)
        else:
            if job.done == 0:
                win = np.lib.stride_tricks.sliding_window_view(self._block_input(job), lv.length, axis=0)  # (bs, C, L)
                job.u_f = np.ascontiguousarray(win.transpose(0, 2, 1).reshape(lv.bs, lv.length * self.channels))
            g0, g1 = lv.groups[job.done]
            self._add(t0, g0, g1, job.u_f @ lv.wt[job.done])
        job.done += 1

    def _block_input(self, job: _Job) -> np.ndarray:
        """Input rows ``(span, C)`` of a block: samples ``t0 - hi + 1 .. t0 + bs - 1 - lo``."""
        lv = job.level
        r0 = job.t0 - lv.hi + 1 - self._base
        return self._buf[r0 : r0 + lv.span]

    def _add(self, t0: int, g0: int, g1: int, out: np.ndarray) -> None:
        """Accumulate ``out (bs, g1-g0)`` into the ring rows ``t0 .. t0+bs-1``, columns g0:g1."""
        bs = out.shape[0]
        r0 = t0 & (self._ring - 1)
        r1 = r0 + bs
        if r1 <= self._ring:
            self._acc[r0:r1, g0:g1] += out
        else:
            cut = self._ring - r0
            self._acc[r0:, g0:g1] += out[:cut]
            self._acc[: r1 - self._ring, g0:g1] += out[cut:]

    # ------------------------------------------------------------ convenience
    def predict_series(self, xy: np.ndarray) -> np.ndarray:
        """Stream a whole series ``(2, n)`` from a fresh state: column ``k`` of the result
        ``(2, n)`` is ``push(*xy[:, k])``, the forecast of ``xy[:, k + horizon]`` (NaN for
        ``k < N - 1``), i.e. the inverse-scaled batch output for the window starting at
        ``k - N + 1``."""
        return _stream(self, xy)


class PlainStreamingPredictor(_FrameGuard):
    """Reference streaming predictor: one ``H1 x C N`` matrix-vector product per sample.

    ``backend`` "numpy" (float32 BLAS) or "torch" (``torch.mv`` + the model's later
    layers, one thread as set by the caller). Same API as :class:`StreamingPredictor`.
    """

    def __init__(self, model: PatchMLP, scaler: MinMaxScaler, horizon: int | None = None, backend: str = "numpy"):
        cfg = model.cfg
        if horizon is not None and int(horizon) != cfg.horizon:
            raise ValueError(f"horizon {horizon} differs from the model's ({cfg.horizon})")
        if backend not in ("numpy", "torch"):
            raise ValueError(f"backend must be 'numpy' or 'torch', got {backend!r}")
        self.backend = backend
        self.horizon = cfg.horizon
        self.n_taps = n = cfg.window
        self.channels = c = cfg.channels
        a, b, layers = _numpy_layers(model)
        self.h1 = a.shape[0]
        # (H1, N*C), element [o, k*C + c] = A[o, c, k]: rows buf[t-N+1 .. t]
        self.w = np.ascontiguousarray(a.transpose(0, 2, 1).reshape(self.h1, n * c))
        self.bias = b
        self.tail = _MLPTail(layers)
        self.lo_scale = scaler.lo.astype(np.float64)
        self.span_scale = (scaler.hi - scaler.lo).astype(np.float64)
        if backend == "torch":
            import torch

            self._torch = torch
            self._tw = torch.from_numpy(self.w)
            self._tb = torch.from_numpy(b)
            self._tlayers = [(torch.from_numpy(w), torch.from_numpy(bb)) for w, bb in layers]
        self.reset()

    def reset(self) -> None:
        n, c = self.n_taps, self.channels
        self._cap = 8 * n
        self._buf = np.zeros((self._cap, c), dtype=np.float32)
        self._row = n - 1  # next row to write
        self._t = -1
        self._h = np.empty(self.h1, dtype=np.float32)
        self._nan = np.full(c, np.nan)
        self._guard_reset()
        if self.backend == "torch":
            self._tbuf = self._torch.from_numpy(self._buf)

    def _push(self, x: float, y: float) -> np.ndarray:
        self._t += 1
        self._row += 1
        n = self.n_taps
        if self._row >= self._cap:
            self._buf[: n - 1] = self._buf[self._cap - n + 1 :]
            self._row = n - 1
        row = self._row
        self._buf[row, 0] = (x - self.lo_scale[0]) / self.span_scale[0]
        self._buf[row, 1] = (y - self.lo_scale[1]) / self.span_scale[1]
        if self._t < n - 1:
            return self._nan.copy()
        if self.backend == "torch":
            torch = self._torch
            z = torch.addmv(self._tb, self._tw, self._tbuf[row - n + 1 : row + 1].reshape(-1))
            last = len(self._tlayers) - 1
            for i, (w, bb) in enumerate(self._tlayers):
                z = torch.addmv(bb, w, torch.relu(z) if i == 0 else z)
                if i < last:
                    z = torch.relu(z)
            return z.numpy() * self.span_scale + self.lo_scale
        h = self._h
        np.dot(self.w, self._buf[row - n + 1 : row + 1].reshape(-1), out=h)
        h += self.bias
        return self.tail(h) * self.span_scale + self.lo_scale

    def background(self) -> None:
        """Nothing is deferred in the plain way."""

    def predict_series(self, xy: np.ndarray) -> np.ndarray:
        return _stream(self, xy)


def _stream(predictor, xy: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[0] != predictor.channels:
        raise ValueError(f"expected a ({predictor.channels}, n) series, got shape {xy.shape}")
    predictor.reset()
    n = xy.shape[1]
    out = np.empty((predictor.channels, n))
    push, background = predictor.push, predictor.background
    xs, ys = xy[0].tolist(), xy[1].tolist()
    for k in range(n):
        out[:, k] = push(xs[k], ys[k])
        background()
    return out


def timed_stream(predictor, xy: np.ndarray) -> dict:
    """Stream ``xy (2, n)`` sample by sample, timing each ``push`` (latency) and each
    ``push + background`` (compute). Returns per-sample arrays in seconds and the forecasts."""
    import time

    xy = np.asarray(xy, dtype=np.float64)
    predictor.reset()
    n = xy.shape[1]
    lat = np.empty(n)
    comp = np.empty(n)
    out = np.empty((predictor.channels, n))
    push, background = predictor.push, predictor.background
    clock = time.perf_counter
    xs, ys = xy[0].tolist(), xy[1].tolist()
    for k in range(n):
        t0 = clock()
        f = push(xs[k], ys[k])
        t1 = clock()
        background()
        t2 = clock()
        out[:, k] = f
        lat[k] = t1 - t0
        comp[k] = t2 - t0
    return {"latency_s": lat, "compute_s": comp, "forecast": out}
