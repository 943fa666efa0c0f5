# Benchmark (on demand, not part of `all`): snakemake --cores 2 bench


rule bench:
    output:
        json="results/bench/bench.json",
        markdown="results/bench/bench.md",
    params:
        cfg=cfg_json("data", "model", "control"),
    log:
        "logs/bench.log",
    threads: 2
    resources:
        mem_mb=8000,
        runtime=60,
        cpus_per_task=2,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing bench --config {params.cfg} --out results/bench > {log} 2>&1"
