# Sensor faults and a saturating mirror: every controller under each fault of faults.inject and the
# windup check, on a few test minutes (tables/faults.csv, docs/faults.md). Opt-in: part of `all`
# only with faults.enabled (config/quick.yaml and config/faults.yaml turn it on); else `snakemake faults`.


rule faults:
    input:
        index=f"{RES}/data/index.csv",
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
        models=model_files,
        control=faults_controller_files,
    output:
        table=report(f"{RES}/tables/faults.csv", caption="../report/faults.rst", category="4. Results"),
        summary=f"{RES}/tables/faults_summary.csv",
        png=report(f"{RES}/figures/faults.png", caption="../report/faults.rst", category="6. Figures"),
        pdf=f"{RES}/figures/faults.pdf",
    params:
        control=lambda wc, input: os.path.dirname(input.pid),
        models=lambda wc, input: sibling(input.pid, "models"),
        cfg=cfg_json("model", "linear", "predictors", "controllers", "control", "faults", "actuator", "adaptive",
                     "supervisor", "control_learning", "identification"),
    log:
        f"{LOGS}/faults.log",
    benchmark:
        f"{BENCH}/faults.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing faults --config {params.cfg} --index {input.index} --control-dir {params.control}"
        " --models-dir {params.models} --out {output.table} --summary {output.summary} --figure {output.png}"
        " > {log} 2>&1"
