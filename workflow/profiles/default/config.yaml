# Local profile (Snakemake loads workflow/profiles/default on every run unless
# --workflow-profile names another): this machine's 2 cores and 24 GB.
# Per-rule resources (mem_mb, runtime in minutes, cpus_per_task) are in the rules; these
# are the defaults of a rule that names none. `resources` caps what runs at once.
cores: 2
default-resources:
  mem_mb: 2000
  runtime: 30
  cpus_per_task: 1
resources:
  mem_mb: 20000
