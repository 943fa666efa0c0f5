import logging, time, sys, torch
torch.set_num_threads(1)
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
from predictive_pointing.config import load_config
from predictive_pointing.stages import realism
cfg = load_config("config/config.yaml")
cfg["control"]["servo_gains"] = sys.argv[1]
cfg["realism"]["mirror_error_pct"] = [0, -5, 5, -10, 10]
cfg["realism"]["noise_levels"] = [0.0, "floor", 0.05]
out = sys.argv[2]
t=time.time(); c=time.process_time()
o = realism.main(cfg, "/tmp/rl/default/data/index.csv", "/tmp/rl/default/control", "/tmp/rl/default/models", out, out.replace(".csv",".png"))
print(o, 'wall', time.time()-t, 'cpu', time.process_time()-c)
