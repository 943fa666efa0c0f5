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
    shell:
        "predictive-pointing fetch --config {params.cfg} --dest {output.raw} --no-progress > {log} 2>&1"


def prepare_raw(wildcards):
    if config["data"]["source"] == "rodare":
        return config["data"]["path"] or f"{RES}/raw"
    if config["data"]["source"] == "local":
        return config["data"]["path"]
    return []


checkpoint prepare:
    input:
        raw=prepare_raw,
    output:
        index=f"{RES}/data/index.csv",
        segments=directory(f"{RES}/data/segments"),
    params:
        cfg=cfg_json("data", "model"),
        raw=lambda wc, input: f"--raw {input.raw}" if input.raw else "",
    log:
        f"{LOGS}/prepare.log",
    benchmark:
        f"{BENCH}/prepare.tsv"
    threads: 2
    shell:
        "predictive-pointing prepare --config {params.cfg} --out {RES}/data {params.raw} --jobs {threads} > {log} 2>&1"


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
    shell:
        "predictive-pointing summary --index {input.index} --out {output.table} --psd {output.psd} > {log} 2>&1"
