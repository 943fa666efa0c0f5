# Forecasters: the paper's Patch-MLP (one training rule) and the linear (Wiener) baseline.


rule train_patchmlp:
    input:
        index=f"{RES}/data/index.csv",
    output:
        model=f"{RES}/models/patchmlp.pt",
        history=f"{RES}/models/patchmlp_history.json",
        curve=report(f"{RES}/models/loss_curve.png", caption="../report/loss_curve.rst", category="2. Forecasters"),
        curve_pdf=f"{RES}/models/loss_curve.pdf",
    params:
        models=lambda wc, output: os.path.dirname(output.model),
        cfg=cfg_json("model"),
    log:
        f"{LOGS}/train_patchmlp.log",
    benchmark:
        f"{BENCH}/train_patchmlp.tsv"
    priority: PRIORITY["first"]
    threads: config["model"]["threads"]
    resources:
        mem_mb=8000,
        runtime=240,
        cpus_per_task=config["model"]["threads"],
        gpu=1 if config["model"]["device"] == "cuda" else 0,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing train --config {params.cfg} --index {input.index} --models-dir {params.models}"
        " --model patchmlp --threads {threads} > {log} 2>&1"


rule train_linear:
    input:
        index=f"{RES}/data/index.csv",
    output:
        model=f"{RES}/models/linear.npz",
        history=f"{RES}/models/linear_history.json",
    params:
        models=lambda wc, output: os.path.dirname(output.model),
        cfg=cfg_json("model", "linear"),
    log:
        f"{LOGS}/train_linear.log",
    benchmark:
        f"{BENCH}/train_linear.tsv"
    priority: PRIORITY["head"]
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing train --config {params.cfg} --index {input.index} --models-dir {params.models}"
        " --model linear --threads {threads} > {log} 2>&1"


rule validation_table:
    input:
        index=f"{RES}/data/index.csv",
        models=model_files,
    output:
        table=report(f"{RES}/tables/validation_mse.csv", caption="../report/validation_mse.rst", category="2. Forecasters"),
    params:
        models=lambda wc, output: sibling(output.table, "models"),
        cfg=cfg_json("model", "linear", "predictors"),
    log:
        f"{LOGS}/validation_table.log",
    benchmark:
        f"{BENCH}/validation_table.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing forecast --config {params.cfg} --index {input.index} --models-dir {params.models}"
        " --validation-table {output.table} --threads {threads} > {log} 2>&1"


# The paper's retrain policy (predictor patchmlp_retrained): the plan says which minute
# triggers a fine-tune (a line the model's training minute lacked); one job per fine-tune.
checkpoint retrain_plan:
    input:
        index=f"{RES}/data/index.csv",
    output:
        plan=f"{RES}/models/retrained/plan.csv",
    params:
        cfg=cfg_json("diagnostics"),
    log:
        f"{LOGS}/retrain_plan.log",
    benchmark:
        f"{BENCH}/retrain_plan.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing retrain --config {params.cfg} --index {input.index} --plan {output.plan} > {log} 2>&1"


rule retrain:
    input:
        index=f"{RES}/data/index.csv",
        model=f"{RES}/models/patchmlp.pt",
    output:
        model=f"{RES}/models/retrained/{{trained_on}}.pt",
    params:
        models=lambda wc, input: os.path.dirname(input.model),
        cfg=cfg_json("model", "retrain"),
    log:
        f"{LOGS}/retrain/{{trained_on}}.log",
    benchmark:
        f"{BENCH}/retrain/{{trained_on}}.tsv"
    threads: config["model"]["threads"]
    resources:
        mem_mb=8000,
        runtime=120,
        cpus_per_task=config["model"]["threads"],
        gpu=1 if config["model"]["device"] == "cuda" else 0,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing retrain --config {params.cfg} --index {input.index} --models-dir {params.models}"
        " --segment {wildcards.trained_on} --out {output.model} --threads {threads} > {log} 2>&1"


# Control-aware learning (opt-in: only when a variant is in `controllers`): the Patch-MLP
# trained through the mirror (feedforward_neural[_robust]), the forecaster trained on its PID
# loop's residual (patchmlp_control), and the robust linear feedforward.
rule train_control:
    input:
        unpack(control_training_inputs),
    output:
        model=f"{RES}/models/{{variant}}.pt",
        history=f"{RES}/models/{{variant}}_history.json",
    wildcard_constraints:
        variant="|".join(c for c, ext in CONTROL_LEARNING.items() if ext == "pt"),
    params:
        control=lambda wc, input: os.path.dirname(input.pid),
        models=lambda wc, output: os.path.dirname(output.model),
        cfg=cfg_json("model", "control", "control_learning"),
    log:
        f"{LOGS}/train_control/{{variant}}.log",
    benchmark:
        f"{BENCH}/train_control/{{variant}}.tsv"
    threads: config["model"]["threads"]
    resources:
        mem_mb=8000,
        runtime=60,
        cpus_per_task=config["model"]["threads"],
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing train-control --config {params.cfg} --index {input.index} --control-dir {params.control}"
        " --models-dir {params.models} --model {wildcards.variant} --threads {threads} > {log} 2>&1"


rule train_feedforward_robust:
    input:
        index=f"{RES}/data/index.csv",
        pid=f"{RES}/control/pid.json",
    output:
        model=f"{RES}/models/feedforward_robust.npz",
        history=f"{RES}/models/feedforward_robust_history.json",
    params:
        control=lambda wc, input: os.path.dirname(input.pid),
        models=lambda wc, output: os.path.dirname(output.model),
        cfg=cfg_json("model", "control", "control_learning"),
    log:
        f"{LOGS}/train_control/feedforward_robust.log",
    benchmark:
        f"{BENCH}/train_control/feedforward_robust.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing train-control --config {params.cfg} --index {input.index} --control-dir {params.control}"
        " --models-dir {params.models} --model feedforward_robust --threads {threads} > {log} 2>&1"


# Mirror-error sensitivity of every feedforward variant configured (when one of MIRROR_AWARE is):
# trained once with the model mirror, evaluated with true mirrors off by
# control_learning.robust.sensitivity_pct, on the training segment's validation part.
rule mirror_sensitivity:
    input:
        index=f"{RES}/data/index.csv",
        pid=f"{RES}/control/pid.json",
        models=control_model_files,
    output:
        table=f"{RES}/tables/mirror_sensitivity.csv",
        summary=f"{RES}/tables/mirror_sensitivity.json",
    params:
        control=lambda wc, input: os.path.dirname(input.pid),
        models=f"{RES}/models",
        cfg=cfg_json("model", "control", "control_learning", "controllers", "adaptive", "identification"),
    log:
        f"{LOGS}/train_control/mirror_sensitivity.log",
    benchmark:
        f"{BENCH}/train_control/mirror_sensitivity.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing train-control --config {params.cfg} --index {input.index} --control-dir {params.control}"
        " --models-dir {params.models} --model sensitivity --sensitivity-csv {output.table} > {log} 2>&1"
