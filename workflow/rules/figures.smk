# Every reproducible figure of the paper, plus the predictor comparison, as PNG and PDF.

FIGURES = [
    "mirror_step",
    "trajectories",
    "distribution",
    "psd_linear",
    "psd_log",
    "psd_raw",
    "gains_over_time",
    "failure_spectra",
    "allan",
    "cumulative_rms",
    "bode",
    "prediction_error",
    "predictor_comparison",
    "adaptation",
    "bound",
]


rule figures:
    input:
        index=f"{RES}/data/index.csv",
        sims=simulated("npz"),  # and forecasts/<id>.npz: the simulate batches write both
        segments=f"{RES}/tables/segments.csv",
        reductions=f"{RES}/tables/reductions.csv",
        failures=f"{RES}/diagnostics/failures.csv",
        bound=f"{RES}/tables/bound.csv",
        pid=f"{RES}/control/pid.json",
    output:
        png=[
            report(f"{RES}/figures/{name}.png", caption=f"../report/{name}.rst", category="6. Figures")
            for name in FIGURES
        ],
        pdf=[f"{RES}/figures/{name}.pdf" for name in FIGURES],
    params:
        resdir=lambda wc, input: dataset_dir(input.index),
        outdir=lambda wc, output: os.path.dirname(output.png[0]),
        cfg=cfg_json("predictors", "model", "control", "metrics", "diagnostics", "figures"),
    log:
        f"{LOGS}/figures.log",
    benchmark:
        f"{BENCH}/figures.tsv"
    priority: PRIORITY["path"]
    threads: 1
    resources:
        mem_mb=8000,
        runtime=60,
        cpus_per_task=1,
    conda:
        "../envs/pipeline.yaml"
    shell:
        "predictive-pointing figures --config {params.cfg} --results-dir {params.resdir} --index {input.index}"
        " --out-dir {params.outdir} > {log} 2>&1"
