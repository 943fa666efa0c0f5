import sys, time, json
from predictive_pointing.data.synthetic import SyntheticParams, generate_segment
from predictive_pointing.model.patch_mlp import PatchMLPConfig
from predictive_pointing.model.train import train_patchmlp
chunk = int(sys.argv[1]); lr = float(sys.argv[2]); epochs = int(sys.argv[3]) if len(sys.argv) > 3 else 50
seg = generate_segment(SyntheticParams(seed=4034), 0)
xy = seg.xy[:, : int(round(20 / seg.ts))]
c = PatchMLPConfig(chunk=chunk, lr=lr, epochs=epochs, trainer="fast")
h = train_patchmlp(xy, seg.ts, c, threads=1, progress=False).history
print(json.dumps({"chunk": chunk, "lr": lr, "best": h["best_val_loss"], "epoch": h["best_epoch"], "s": h["total_seconds"]}))
