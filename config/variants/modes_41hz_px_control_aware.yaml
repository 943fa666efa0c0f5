# Variant A with every control-aware controller (issue 11):
# snakemake --cores 2 --configfile config/variants/modes_41hz_px.yaml config/variants/modes_41hz_px_control_aware.yaml
data:
  name: variant_modes_41hz_px_control_aware
controllers: [feedforward, feedforward_adaptive, linear_adaptive, supervised,
              feedforward_robust, feedforward_neural, feedforward_neural_robust, patchmlp_control]
