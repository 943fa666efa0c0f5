# Controllers: PID tuned once on the training segment, then every segment simulated.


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
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing tune --config {params.cfg} --index {input.index} --out-dir {params.outdir} {params.latency} > {log} 2>&1"


rule simulate:
    input:
        index=f"{RES}/data/index.csv",
        forecasts=f"{RES}/forecasts/{{seg}}.npz",
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
    output:
        npz=f"{RES}/simulate/{{seg}}.npz",
        csv=f"{RES}/simulate/{{seg}}.csv",
    params:
        control=lambda wc, input: os.path.dirname(input.pid),
        cfg=cfg_json("model", "control", "metrics"),
    log:
        f"{LOGS}/simulate/{{seg}}.log",
    benchmark:
        f"{BENCH}/simulate/{{seg}}.tsv"
    threads: 1
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing simulate --config {params.cfg} --index {input.index} --forecasts {input.forecasts}"
        " --control-dir {params.control} --segment {wildcards.seg} --out {output.npz} > {log} 2>&1"
