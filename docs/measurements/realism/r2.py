import logging, time, sys, torch
torch.set_num_threads(1)
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
from predictive_pointing.config import load_config
from predictive_pointing.stages import realism
cfg = load_config("config/config.yaml")
cfg["realism"]["segments"] = int(sys.argv[1])
cfg["realism"]["duration_s"] = float(sys.argv[2])
if len(sys.argv) > 4: cfg["realism"]["controllers"] = sys.argv[4].split(",")
out=sys.argv[3]
t=time.time(); c=time.process_time()
o = realism.main(cfg, "/tmp/rl/default/data/index.csv", "/tmp/rl/default/control", "/tmp/rl/default/models", out, out.replace(".csv",".png"))
print(o, 'wall', time.time()-t, 'cpu', time.process_time()-c)
