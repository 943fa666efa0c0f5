# Controllers: PID tuned once on the training segment, then every segment forecast and simulated.


rule tune:
    input:
        index=f"{RES}/data/index.csv",
        bench=measured_latency_input,
    output:
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
        sensitivity=report(
            f"{RES}/control/feedforward_sensitivity.csv",
            caption="../report/feedforward_sensitivity.rst",
            category="3. Control",
        ),
    params:
        outdir=lambda wc, output: os.path.dirname(output.pid),
        latency=lambda wc, input: measured_latency_arg(input.bench),
        cfg=cfg_json("model", "control"),
    log:
        f"{LOGS}/tune.log",
    benchmark:
        f"{BENCH}/tune.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing tune --config {params.cfg} --index {input.index} --out-dir {params.outdir} {params.latency} > {log} 2>&1"


# One process per segment forecasts with every predictor and simulates every controller
# (Python start-up and imports dominate a segment's work; see README "Performance").
rule simulate:
    input:
        index=f"{RES}/data/index.csv",
        models=segment_models,
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
    output:
        forecasts=f"{RES}/forecasts/{{seg}}.npz",
        npz=f"{RES}/simulate/{{seg}}.npz",
        csv=f"{RES}/simulate/{{seg}}.csv",
        events=f"{RES}/simulate/events/{{seg}}.csv",
    params:
        control=lambda wc, input: os.path.dirname(input.pid),
        models=lambda wc, output: sibling(output.forecasts, "models"),
        cfg=cfg_json("model", "linear", "predictors", "controllers", "control", "metrics", "adaptive", "supervisor",
                     "control_learning", "identification"),
    log:
        f"{LOGS}/simulate/{{seg}}.log",
    benchmark:
        f"{BENCH}/simulate/{{seg}}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing simulate --config {params.cfg} --index {input.index} --forecast"
        " --models-dir {params.models} --forecasts {output.forecasts} --threads {threads}"
        " --control-dir {params.control} --segment {wildcards.seg} --out {output.npz} > {log} 2>&1"
