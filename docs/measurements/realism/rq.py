import logging, time, sys, torch
torch.set_num_threads(1)
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
from predictive_pointing.config import load_config
from predictive_pointing.stages import realism
cfg = load_config("config/quick.yaml")
t=time.time(); c=time.process_time()
o = realism.main(cfg, "/tmp/rl/quick/data/index.csv", "/tmp/rl/quick/control", "/tmp/rl/quick/models", "/tmp/rl/quick/tables/realism.csv", "/tmp/rl/quick/figures/realism.png")
print(o, 'wall', time.time()-t, 'cpu', time.process_time()-c)
