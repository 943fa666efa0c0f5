# Data stage: fetch (RODARE only) -> prepare (checkpoint: the index drives per-segment jobs) -> summary.

rule fetch:
    output:
        manifest=f"{RAW}/manifest.json",
    params:
        cfg=cfg_json("data"),
        dest=lambda wc, output: shlex.quote(os.path.dirname(output.manifest)),
    log:
        f"{LOGS}/fetch.log",
    benchmark:
        f"{BENCH}/fetch.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=60,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing fetch --config {params.cfg} --dest {params.dest} --no-progress > {log} 2>&1"


checkpoint prepare:
    input:
        unpack(prepare_input),
    output:
        index=f"{RES}/data/index.csv",
        segments=directory(f"{RES}/data/segments"),
    params:
        outdir=lambda wc, output: os.path.dirname(output.index),
        cfg=cfg_json("data"),
        min_samples=config["model"]["window"] + config["model"]["horizon"],
        raw=prepare_raw_arg,
    log:
        f"{LOGS}/prepare.log",
    benchmark:
        f"{BENCH}/prepare.tsv"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=2,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing prepare --config {params.cfg} --out {params.outdir} {params.raw} --min-samples {params.min_samples} --jobs {threads} > {log} 2>&1"


rule data_summary:
    input:
        index=f"{RES}/data/index.csv",
    output:
        table=f"{RES}/data/summary.csv",
        psd=report(f"{RES}/data/summary_psd.png", caption="../report/data_psd.rst", category="1. Data"),
        psd_pdf=f"{RES}/data/summary_psd.pdf",
    log:
        f"{LOGS}/data_summary.log",
    benchmark:
        f"{BENCH}/data_summary.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing summary --index {input.index} --out {output.table} --psd {output.psd} > {log} 2>&1"
