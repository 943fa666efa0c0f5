# Metrics, gains, reductions vs the traditional PID, and the failure diagnostics.


rule evaluate:
    input:
        index=f"{RES}/data/index.csv",
        rows=simulated("csv", "test"),
        pid=f"{RES}/control/pid.json",
    output:
        segments=report(f"{RES}/tables/segments.csv", caption="../report/segments.rst", category="4. Results"),
        reductions=report(f"{RES}/tables/reductions.csv", caption="../report/reductions.rst", category="4. Results"),
        markdown=f"{RES}/tables/reductions.md",
        capture=report(f"{RES}/tables/capture.csv", caption="../report/capture.rst", category="4. Results"),
        drift=report(f"{RES}/tables/drift.csv", caption="../report/drift.rst", category="4. Results"),
        failures=report(f"{RES}/diagnostics/failures.csv", caption="../report/failures.rst", category="5. Failures"),
        association=f"{RES}/diagnostics/line_association.csv",
        by_controller=report(
            f"{RES}/diagnostics/failures_by_controller.csv", caption="../report/failures_by_controller.rst", category="5. Failures"
        ),
        bound=f"{RES}/tables/bound.csv",
        under_bound=f"{RES}/diagnostics/under_bound.csv",
        adaptation=f"{RES}/tables/adaptation_events.csv",
    params:
        simdir=lambda wc, input: sibling(input.index, "simulate"),
        outdir=lambda wc, input: dataset_dir(input.index),
        control=lambda wc, input: os.path.dirname(input.pid),
        cfg=cfg_json("predictors", "metrics", "diagnostics", "bound"),
    log:
        f"{LOGS}/evaluate.log",
    benchmark:
        f"{BENCH}/evaluate.tsv"
    priority: PRIORITY["path"]
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing evaluate --config {params.cfg} --index {input.index} --sim-dir {params.simdir}"
        " --out-dir {params.outdir} --control-dir {params.control} > {log} 2>&1"
