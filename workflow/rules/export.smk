# Controller bundles for the test bench (opt-in, not in `all`): snakemake --cores 2 export
# One bundle per configured controller under results/<name>/export/<controller>/ (docs/bench.md).


rule export:
    input:
        index=f"{RES}/data/index.csv",
        pid=f"{RES}/control/pid.json",
        feedforward=f"{RES}/control/feedforward.npz",
        models=model_files,
    output:
        summary=f"{RES}/export/export.json",
    params:
        resdir=lambda wc, input: dataset_dir(input.index),
        outdir=lambda wc, output: os.path.dirname(output.summary),
        cfg=lambda wildcards: cfg_json(*config),
    log:
        f"{LOGS}/export.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=20,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing export --config {params.cfg} --results {params.resdir} --out {params.outdir} > {log} 2>&1"
