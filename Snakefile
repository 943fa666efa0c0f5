# predictive-pointing: Patch-MLP predictive beam-pointing stabilisation, reproduced.
# Table of contents; every rule is one call of the `predictive-pointing` CLI.
from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "config/config.yaml"


validate(config, schema="workflow/schemas/config.schema.yaml")


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/data.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/rerun.smk"
include: "workflow/rules/realism.smk"
include: "workflow/rules/faults.smk"
include: "workflow/rules/bench.smk"
include: "workflow/rules/sweep.smk"
include: "workflow/rules/export.smk"


rule all:
    input:
        all_outputs,
    default_target: True
