# Downstream sensing without a position readback, the true mirror 5 % slower than the model, on the default
# twin (docs/adaptation_safety.md, "Flipping refits: the loop by time-marching"). Build what march.py reads:
#   snakemake --cores 2 --configfile docs/measurements/safe_adaptation/downstream_march/config.yaml \
#       -- results/ds_march/control/pid.json results/ds_march/models/patchmlp.pt results/ds_march/models/linear.npz
data:
  name: ds_march
control:
  sensing: downstream
  mirror_error:
    f_pct: -5.0
workflow:
  segments_per_job: 2
