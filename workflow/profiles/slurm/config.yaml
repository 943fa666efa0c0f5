# SLURM profile: snakemake --workflow-profile workflow/profiles/slurm sweep
# (needs the plugin: pip install -e '.[cluster]'; see README "Running on a cluster").
# Given as --workflow-profile it replaces workflow/profiles/default; every key here is a
# snakemake command-line option without its dashes.
executor: slurm
jobs: 100                        # SLURM jobs queued or running at once
latency-wait: 60                 # seconds to wait for outputs on a shared file system
retries: 1                       # resubmit a failed job once (node trouble)
rerun-incomplete: true
max-status-checks-per-second: 1

# Resources of a rule that names none; mem_mb is per job, runtime in minutes.
default-resources:
  mem_mb: 2000
  runtime: 30
  cpus_per_task: 1
  # slurm_partition: "<your partition>"
  # slurm_account: "<your account>"

# Per-rule resources (the rules carry the same in their resources: block; these win, key by key).
# GPU: the training rules ask for gpu=1 themselves when model.device is cuda.
set-resources:
  fetch:                {mem_mb: 1000, runtime: 60, cpus_per_task: 1}
  prepare:              {mem_mb: 4000, runtime: 30, cpus_per_task: 2}
  data_summary:         {mem_mb: 2000, runtime: 15, cpus_per_task: 1}
  train_patchmlp:       {mem_mb: 8000, runtime: 240}   # cpus_per_task: model.threads (the rule)
  train_linear:         {mem_mb: 4000, runtime: 30, cpus_per_task: 1}
  validation_table:     {mem_mb: 4000, runtime: 30, cpus_per_task: 1}
  retrain_plan:         {mem_mb: 2000, runtime: 15, cpus_per_task: 1}
  retrain:              {mem_mb: 8000, runtime: 120}   # cpus_per_task: model.threads (the rule)
  tune:                 {mem_mb: 2000, runtime: 30, cpus_per_task: 1}
  simulate:             {mem_mb: 3000, runtime: 20, cpus_per_task: 1}   # one batch of workflow.segments_per_job segments
  evaluate:             {mem_mb: 4000, runtime: 30, cpus_per_task: 1}
  figures:              {mem_mb: 8000, runtime: 60, cpus_per_task: 1}
  record:               {mem_mb: 8000, runtime: 60, cpus_per_task: 1}
  bench:                {mem_mb: 8000, runtime: 60, cpus_per_task: 2}
  sweep_train_patchmlp: {mem_mb: 8000, runtime: 240}   # cpus_per_task: model.threads (the rule)
  sweep_train_linear:   {mem_mb: 4000, runtime: 30, cpus_per_task: 1}
  sweep_forecast:       {mem_mb: 3000, runtime: 10, cpus_per_task: 1}
  sweep_tune:           {mem_mb: 2000, runtime: 30, cpus_per_task: 1}
  sweep_point:          {mem_mb: 4000, runtime: 60, cpus_per_task: 1}
  sweep_summary:        {mem_mb: 2000, runtime: 15, cpus_per_task: 1}

# simulate is batched by the workflow itself (workflow.segments_per_job segments per job: 4 jobs
# for 111 segments at the default 28), so it needs no grouping: each batch is one SLURM job of a
# minute or two. The sweep's per-segment forecast jobs (seconds each, 110 per swept horizon) run
# 20 to a SLURM job instead of flooding the queue: a group job takes 20 connected components.
groups:
  sweep_forecast: sweep_forecasts
group-components:
  sweep_forecasts: 20
