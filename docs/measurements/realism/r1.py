import logging, time, sys
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
from predictive_pointing.config import load_config
from predictive_pointing.stages import realism
cfg = load_config("config/config.yaml")
cfg["predictors"] = sys.argv[1].split(",")
cfg["realism"]["segments"] = int(sys.argv[2])
t=time.time()
out = realism.main(cfg, "/tmp/rl/default/data/index.csv", "/tmp/rl/default/control", "/tmp/rl/default/models", sys.argv[3], sys.argv[3].replace(".csv",".png"))
print(out, time.time()-t)
