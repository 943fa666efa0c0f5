"""What control/adaptive.py's _block_grams would save with np.einsum instead of a stacked matmul.

    python docs/measurements/fast_workflow/block_grams_einsum.py RESULTS_DIR SEGMENT

Simulates every controller of the default config on one segment twice in one process, as it
is and with _block_grams' four stacked products ``PsT @ Ps`` replaced by ``np.einsum`` (patched
in memory from the module's own source; the file is not changed), and prints the CPU seconds
of each and the largest difference of the residuals. adaptive.py belonged to another helper
when this was measured.
"""

import inspect
import sys
import time
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.control import adaptive
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.simulation import read_forecasts, segment_arrays, simulate_segment
from predictive_pointing.stages import forecast as forecast_stage

res, seg_id = Path(sys.argv[1]), sys.argv[2]
cfg = load_config()
idx = read_index(res / "data" / "index.csv")
row = idx[idx["segment_id"] == seg_id].iloc[0]
seg = read_segment(row["path"], row)
fc_path = Path("/tmp") / f"fc_{seg_id}.npz"
forecast_stage.forecast_segment(idx, seg_id, forecast_stage.load_forecasters(cfg, res / "models", threads=1), fc_path)
fc, warmup = read_forecasts(fc_path, seg.xy.shape[1])


def run():
    t0 = time.process_time()
    sim = simulate_segment(cfg, seg, fc, warmup, res / "control", res / "models")
    return time.process_time() - t0, segment_arrays(seg.xy, sim, seg.ts)


run()  # imports and caches
t_orig, a = run()
src = inspect.getsource(adaptive._block_grams)
patched = (src.replace("PsT @ Ps", 'np.einsum("bip,biq->bpq", Ps, Ps, optimize=True)')
              .replace("PsT @ Ys", 'np.einsum("bip,biq->bpq", Ps, Ys, optimize=True)')
              .replace("PvT @ Pv", 'np.einsum("bip,biq->bpq", Pv, Pv, optimize=True)')
              .replace("PvT @ Yv", 'np.einsum("bip,biq->bpq", Pv, Yv, optimize=True)'))
assert patched != src, "no stacked product found: _block_grams has changed"
exec(patched, adaptive.__dict__)
t_new, b = run()
diff = max(float(np.max(np.abs(a[k].astype(float) - b[k].astype(float)))) for k in a if k.startswith("residual_"))
print(f"segment {seg_id}: simulate CPU s {t_orig:.2f} as is, {t_new:.2f} with einsum in _block_grams "
      f"({t_orig / t_new:.2f}x); largest residual difference {diff:.3g} (float32 files)")
