# Controllers: PID tuned once on the training segment, then every segment forecast and simulated.


rule tune:
    input:
        index=f"{RES}/data/index.csv",
        bench=measured_latency_input,
    output:
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
    params:
        outdir=lambda wc, output: os.path.dirname(output.pid),
        latency=lambda wc, input: measured_latency_arg(input.bench),
        cfg=cfg_json("model", "control"),
    log:
        f"{LOGS}/tune.log",
    benchmark:
        f"{BENCH}/tune.tsv"
    priority: PRIORITY["head"]
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing tune --config {params.cfg} --index {input.index} --out-dir {params.outdir}"
        " --sensitivity no {params.latency} > {log} 2>&1"


# The feedforward's sensitivity to a mirror-model error (13 fits): no simulate job needs it, so it
# is its own job, beside the batches rather than before them.
rule feedforward_sensitivity:
    input:
        index=f"{RES}/data/index.csv",
        pid=f"{RES}/control/pid.json",
    output:
        sensitivity=report(
            f"{RES}/control/feedforward_sensitivity.csv",
            caption="../report/feedforward_sensitivity.rst",
            category="3. Control",
        ),
    params:
        outdir=lambda wc, input: os.path.dirname(input.pid),
        cfg=cfg_json("model", "control"),
    log:
        f"{LOGS}/feedforward_sensitivity.log",
    benchmark:
        f"{BENCH}/feedforward_sensitivity.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing tune --config {params.cfg} --index {input.index} --out-dir {params.outdir}"
        " --sensitivity only > {log} 2>&1"


# One process per batch of workflow.segments_per_job segments (in the index's order) forecasts
# with every predictor and simulates every controller, loading the models once; it writes the
# same per-segment files as one job per segment would (forecasts/<id>.npz, simulate/<id>.npz/.csv,
# simulate/events/<id>.csv), then the batch's manifest, which the rules that read them depend on
# (common.smk: simulated). Python start-up and imports are paid once per batch
# (docs/measurements/fast_workflow/).
rule simulate:
    input:
        unpack(batch_inputs),
        index=f"{RES}/data/index.csv",
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
    output:
        manifest=f"{RES}/simulate/batches/{{batch}}.json",
    params:
        segments=lambda wc: " ".join(shlex.quote(s) for s in batch_segments(wc)),
        control=lambda wc, input: os.path.dirname(input.pid),
        models=lambda wc, input: sibling(input.pid, "models"),
        simdir=lambda wc, input: sibling(input.pid, "simulate"),
        forecasts=lambda wc, input: sibling(input.pid, "forecasts"),
        cfg=cfg_json("model", "linear", "predictors", "controllers", "control", "metrics", "adaptive", "supervisor",
                     "control_learning", "identification", "lqg", "bound", "actuator"),
    log:
        f"{LOGS}/simulate/batch_{{batch}}.log",
    benchmark:
        f"{BENCH}/simulate/batch_{{batch}}.tsv"
    priority: PRIORITY["path"]
    threads: 1
    resources:
        mem_mb=3000,
        runtime=2 + 2 * int(config["workflow"]["segments_per_job"]),  # minutes
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing simulate --config {params.cfg} --index {input.index} --forecast"
        " --models-dir {params.models} --forecasts-dir {params.forecasts} --sim-dir {params.simdir}"
        " --threads {threads} --control-dir {params.control} --segments {params.segments}"
        " --manifest {output.manifest} > {log} 2>&1"
