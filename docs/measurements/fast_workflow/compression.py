"""np.savez vs np.savez_compressed on one minute's simulate/<id>.npz (CPU time and size).

    python docs/measurements/fast_workflow/compression.py results/<name>/simulate/<id>.npz
"""

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

with np.load(sys.argv[1]) as z:
    arrays = {k: z[k] for k in z.files}
with tempfile.TemporaryDirectory() as tmp:
    for name, save in (("savez", np.savez), ("savez_compressed", np.savez_compressed)):
        path = Path(tmp) / f"{name}.npz"
        t0 = time.process_time()
        save(path, **arrays)
        dt = time.process_time() - t0
        t0 = time.process_time()
        with np.load(path) as z:
            for k in z.files:
                z[k]
        rt = time.process_time() - t0
        print(f"{name}: {path.stat().st_size / 1e6:.1f} MB, write {dt:.2f} s CPU, read {rt:.2f} s CPU")
