# Rerun recordings: training, showcase and degraded segments, and an overview of the gains.


rule record:
    input:
        index=f"{RES}/data/index.csv",
        sims=simulated("npz"),  # and forecasts/<id>.npz: the simulate batches write both
        segments=f"{RES}/tables/segments.csv",
        failures=f"{RES}/diagnostics/failures.csv",
    output:
        recordings=directory(f"{RES}/recordings"),
    params:
        resdir=lambda wc, input: dataset_dir(input.index),
        cfg=cfg_json("figures", "record"),
    log:
        f"{LOGS}/record.log",
    benchmark:
        f"{BENCH}/record.tsv"
    threads: 1
    resources:
        mem_mb=8000,
        runtime=60,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing record --config {params.cfg} --results-dir {params.resdir} --index {input.index}"
        " --out-dir {output.recordings} > {log} 2>&1"
