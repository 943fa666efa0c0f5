"""The tiny config both sweep tests run (local workflow test and the SLURM test)."""

#: config/tiny.yaml of the sweep tests: three 3 s segments, two cheap predictors, one extra controller
TINY = """\
data: {name: tiny, synthetic: {n_segments: 3, duration_s: 3.0, novel_line_segments: [2]}}
predictors: [persistence, linear]
controllers: [feedforward]
linear: {orders: [8, 32]}
diagnostics: {nperseg: 1024}
sweep: {table: config/sweep_test.tsv}
"""
