# The default twin with every control-aware controller (issue 11; opt-in: the neural
# variants add about 1 min of training each, over the default workflow budget).
# snakemake --cores 2 --configfile config/control_aware.yaml   -> results/synthetic_control_aware/
data:
  name: synthetic_control_aware
controllers: [feedforward, feedforward_adaptive, linear_adaptive, supervised,
              feedforward_robust, feedforward_neural, feedforward_neural_robust, patchmlp_control]
