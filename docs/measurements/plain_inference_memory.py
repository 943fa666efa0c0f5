"""Peak memory of the plain batch path over one 60 s segment (issue: must stay under 2 GB).

Run: /usr/bin/time -v python docs/measurements/plain_inference_memory.py
"""
import numpy as np
import torch

from predictive_pointing.data.segments import read_index, train_segment
from predictive_pointing.forecast.patchmlp_forecaster import PatchMLPForecaster

torch.set_num_threads(2)
seg = train_segment(read_index("results/synthetic/data/index.csv"))
fc = PatchMLPForecaster.from_checkpoint("results/synthetic/models/patchmlp.pt", method="plain")
out = fc.predict(seg.xy)
print(seg.n_samples, "samples,", int(np.isfinite(out[0]).sum()), "forecasts")
