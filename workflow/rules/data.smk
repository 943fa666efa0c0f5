# Data stage: fetch (RODARE only) -> prepare (checkpoint: the index drives per-segment jobs) -> summary.


rule fetch:
    output:
        raw=directory(f"{RES}/raw"),
    params:
        cfg=cfg_json("data"),
    log:
        f"{LOGS}/fetch.log",
    benchmark:
        f"{BENCH}/fetch.tsv"
    threads: 1
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing fetch --config {params.cfg} --dest {output.raw} --no-progress > {log} 2>&1"


checkpoint prepare:
    input:
        raw=prepare_raw,
    output:
        index=f"{RES}/data/index.csv",
        segments=directory(f"{RES}/data/segments"),
    params:
        outdir=lambda wc, output: os.path.dirname(output.index),
        cfg=cfg_json("data"),
        min_samples=config["model"]["window"] + config["model"]["horizon"],
        raw=lambda wc, input: f"--raw {input.raw}" if input.raw else "",
    log:
        f"{LOGS}/prepare.log",
    benchmark:
        f"{BENCH}/prepare.tsv"
    threads: 2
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
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing summary --index {input.index} --out {output.table} --psd {output.psd} > {log} 2>&1"
