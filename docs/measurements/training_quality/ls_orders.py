"""Validation MSE of the LS linear predictor at single orders 256/512/1024 (default twin and variant).

Run: OMP_NUM_THREADS=1 python docs/measurements/training_quality/ls_orders.py > docs/measurements/training_quality/ls_orders.jsonl
(the committed jsonl was measured with the machine under load ~11-15; variant 1024 not run)."""
import sys, time, json
sys.path.insert(0, 'docs/measurements/training_quality')
import experiments as e
from predictive_pointing.forecast.linear import LinearForecaster
for data in ("default", "variant"):
    xy = e.DATA[data]()
    for orders in ((256,), (512,), (1024,)):
        t = time.perf_counter(); f = LinearForecaster(5, orders=orders, ridge=1e-6).fit(xy)
        print(json.dumps({"data": data, "order": orders[0], "val_mse": float(f.val_mse[0]), "fit_s": time.perf_counter() - t}), flush=True)
