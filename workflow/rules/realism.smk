# Robustness: every controller vs the traditional PID with a downstream sensor, sensor noise and a wrong mirror model.


rule realism:
    input:
        index=f"{RES}/data/index.csv",
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
        models=model_files,
    output:
        table=report(f"{RES}/tables/realism.csv", caption="../report/realism.rst", category="4. Results"),
        png=report(f"{RES}/figures/realism.png", caption="../report/realism.rst", category="6. Figures"),
        pdf=f"{RES}/figures/realism.pdf",
    params:
        control=lambda wc, input: os.path.dirname(input.pid),
        models=lambda wc, input: sibling(input.pid, "models"),
        cfg=cfg_json("model", "linear", "predictors", "controllers", "control", "realism", "adaptive", "supervisor",
                     "control_learning", "identification"),
    log:
        f"{LOGS}/realism.log",
    benchmark:
        f"{BENCH}/realism.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing realism --config {params.cfg} --index {input.index} --control-dir {params.control}"
        " --models-dir {params.models} --out {output.table} --figure {output.png} > {log} 2>&1"
