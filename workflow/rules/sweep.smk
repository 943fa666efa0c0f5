# Design-space sweep (on demand, not part of `all`): snakemake --cores 2 sweep
# One folder per point of config["sweep"]["table"] (Snakemake's Paramspace names it):
#   results/<name>/sweep/<point>/control/    tune (PID + feedforward for that timing and mirror)
#   results/<name>/sweep/<point>/tables/     every test segment simulated in ONE job, then evaluate's tables
#   results/<name>/sweep/summary.csv, sweep/figures/heatmap_<controller>.png
# Models: a point with the run's horizon shares results/<name>/models with `all`; another
# horizon trains once into sweep/models/horizon~<h>/. Forecasts: once per horizon and test
# segment into sweep/forecasts/horizon~<h>/<id>.npz, shared by every point with that horizon.
from predictive_pointing.sweep.plan import SweepPlan

SWEEP = f"{RES}/sweep"
SWEEP_LOGS = f"{LOGS}/sweep"
SWEEP_BENCH = f"{BENCH}/sweep"
PLAN = SweepPlan(config, RES)  # points, their configs and folders (predictive_pointing/sweep/plan.py)
GPU = 1 if config["model"]["device"] == "cuda" else 0


wildcard_constraints:
    point="[^/]+~[^/]+",
    horizon="[0-9]+",


rule sweep_train_patchmlp:
    input:
        index=f"{RES}/data/index.csv",
    output:
        model=f"{SWEEP}/models/horizon~{{horizon}}/patchmlp.pt",
        history=f"{SWEEP}/models/horizon~{{horizon}}/patchmlp_history.json",
        curve=f"{SWEEP}/models/horizon~{{horizon}}/loss_curve.png",
        curve_pdf=f"{SWEEP}/models/horizon~{{horizon}}/loss_curve.pdf",
    params:
        models=lambda wc, output: os.path.dirname(output.model),
        cfg=lambda wc: PLAN.horizon_json(wc.horizon, ["model"]),
    log:
        f"{SWEEP_LOGS}/models/horizon~{{horizon}}/train_patchmlp.log",
    benchmark:
        f"{SWEEP_BENCH}/models/horizon~{{horizon}}/train_patchmlp.tsv"
    threads: config["model"]["threads"]
    resources:
        mem_mb=8000,
        runtime=240,
        cpus_per_task=config["model"]["threads"],
        gpu=GPU,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing train --config {params.cfg} --index {input.index} --models-dir {params.models}"
        " --model patchmlp --threads {threads} > {log} 2>&1"


rule sweep_train_linear:
    input:
        index=f"{RES}/data/index.csv",
    output:
        model=f"{SWEEP}/models/horizon~{{horizon}}/linear.npz",
        history=f"{SWEEP}/models/horizon~{{horizon}}/linear_history.json",
    params:
        models=lambda wc, output: os.path.dirname(output.model),
        cfg=lambda wc: PLAN.horizon_json(wc.horizon, ["model", "linear"]),
    log:
        f"{SWEEP_LOGS}/models/horizon~{{horizon}}/train_linear.log",
    benchmark:
        f"{SWEEP_BENCH}/models/horizon~{{horizon}}/train_linear.tsv"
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


rule sweep_forecast:
    input:
        index=f"{RES}/data/index.csv",
        models=lambda wc: PLAN.model_files(wc.horizon),
    output:
        f"{SWEEP}/forecasts/horizon~{{horizon}}/{{seg}}.npz",
    params:
        models=lambda wc: PLAN.models_dir(wc.horizon),
        cfg=lambda wc: PLAN.horizon_json(wc.horizon, ["model", "linear", "predictors"]),
    log:
        f"{SWEEP_LOGS}/forecasts/horizon~{{horizon}}/{{seg}}.log",
    benchmark:
        f"{SWEEP_BENCH}/forecasts/horizon~{{horizon}}/{{seg}}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing forecast --config {params.cfg} --index {input.index} --models-dir {params.models}"
        " --segment {wildcards.seg} --out {output} --threads {threads} > {log} 2>&1"


rule sweep_tune:
    input:
        index=f"{RES}/data/index.csv",
        bench=lambda wc: [] if PLAN.sets_latency(wc.point) else measured_latency_input(wc),
    output:
        pid=f"{SWEEP}/{{point}}/control/pid.json",
        feedforward=f"{SWEEP}/{{point}}/control/feedforward.npz",
        sensitivity=f"{SWEEP}/{{point}}/control/feedforward_sensitivity.csv",
    params:
        outdir=lambda wc, output: os.path.dirname(output.pid),
        latency=lambda wc, input: PLAN.latency_arg(wc.point) or measured_latency_arg(input.bench),
        cfg=lambda wc: PLAN.point_json(wc.point, ["model", "control"]),
    log:
        f"{SWEEP_LOGS}/{{point}}/tune.log",
    benchmark:
        f"{SWEEP_BENCH}/{{point}}/tune.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing tune --config {params.cfg} --index {input.index} --out-dir {params.outdir}"
        " {params.latency} > {log} 2>&1"


rule sweep_point:
    input:
        index=f"{RES}/data/index.csv",
        pid=f"{SWEEP}/{{point}}/control/pid.json",
        feedforward=f"{SWEEP}/{{point}}/control/feedforward.npz",
        forecasts=lambda wc: PLAN.point_forecasts(wc.point, segment_ids("test")),
    output:
        point=f"{SWEEP}/{{point}}/point.json",
        reductions=f"{SWEEP}/{{point}}/tables/reductions.csv",
        segments=f"{SWEEP}/{{point}}/tables/segments.csv",
    params:
        outdir=lambda wc, output: os.path.dirname(output.point),
        control=lambda wc, input: os.path.dirname(input.pid),
        forecasts=lambda wc, input: os.path.dirname(input.forecasts[0]),
        models=lambda wc: PLAN.models_dir(PLAN.horizon(wc.point)),
        params=lambda wc: PLAN.params_json(wc.point),
        cfg=lambda wc: PLAN.point_json(wc.point),
    log:
        f"{SWEEP_LOGS}/{{point}}/point.log",
    benchmark:
        f"{SWEEP_BENCH}/{{point}}/point.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing sweep point --config {params.cfg} --index {input.index} --forecasts-dir {params.forecasts}"
        " --control-dir {params.control} --models-dir {params.models} --out-dir {params.outdir} --point {wildcards.point:q} --params {params.params}"
        " > {log} 2>&1"


rule sweep_summary:
    input:
        points=lambda wc: [f"{d}/point.json" for d in PLAN.point_dirs()],
        reductions=lambda wc: [f"{d}/tables/reductions.csv" for d in PLAN.point_dirs()],
    output:
        summary=f"{SWEEP}/summary.csv",
        png=[f"{SWEEP}/figures/heatmap_{c}.png" for c in PLAN.controllers],
        pdf=[f"{SWEEP}/figures/heatmap_{c}.pdf" for c in PLAN.controllers],
    params:
        dirs=lambda wc, input: " ".join(shlex.quote(os.path.dirname(p)) for p in input.points),
        figures=lambda wc, output: os.path.dirname(output.png[0]),
        cfg=cfg_json("data", "control", "sweep"),
    log:
        f"{SWEEP_LOGS}/summary.log",
    benchmark:
        f"{SWEEP_BENCH}/summary.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing sweep summary --config {params.cfg} --out {output.summary} --figures-dir {params.figures}"
        " {params.dirs} > {log} 2>&1"


rule sweep:
    input:
        f"{SWEEP}/summary.csv",
        [f"{SWEEP}/figures/heatmap_{c}.png" for c in PLAN.controllers],
