# Shared helpers of the rules: paths of this dataset, config sections as inline JSON.
import json
import os
import shlex
from types import SimpleNamespace

import pandas as pd

NAME = config["data"].get("name") or config["data"]["source"]
RES = f"results/{NAME}"
LOGS = f"logs/{NAME}"
BENCH = f"benchmarks/{NAME}"


wildcard_constraints:
    seg="[A-Za-z0-9_-]+",
    batch="[0-9]+",

# Scheduling only (never a result): with two cores Snakemake starts the highest priority job that
# is ready (its MILP scheduler: the largest sum of priorities started). The Patch-MLP's training
# first: it takes both cores (model.threads), so it starts right after prepare while both are free
# (a 1-thread job started beside tune would hold it back: 4 s lost so in session 8,
# docs/measurements/fast_workflow/steps/38565b6_snakemake.log, 14:51:13-17); its
# priority beats two 1-thread head jobs together. Then the other training jobs (every simulate
# batch waits for them), then the batches and the serial evaluate -> figures tail; everything else
# (realism, validation table, data summary, the recordings) at 0, so it fills a core while the tail
# runs on the other.
PRIORITY = {"first": 70, "head": 30, "path": 20}


def cfg_json(*sections):
    """The named config sections as one shell-quoted JSON object (tracked as params)."""
    return shlex.quote(json.dumps({s: config[s] for s in sections}, sort_keys=True))


def segment_ids(role=None):
    """Segment ids of the prepared index (after the prepare checkpoint ran)."""
    index = pd.read_csv(checkpoints.prepare.get().output.index, dtype={"segment_id": str})
    if role is not None:
        index = index[index["role"] == role]
    return list(index["segment_id"])


def all_outputs(wildcards):
    """Everything `snakemake --cores 2` reproduces."""
    out = [
        f"{RES}/data/summary.csv",
        f"{RES}/tables/validation_mse.csv",
        f"{RES}/control/pid.json",
        f"{RES}/control/feedforward_sensitivity.csv",
        f"{RES}/tables/reductions.csv",
        f"{RES}/diagnostics/failures.csv",
        f"{RES}/recordings",
        f"{RES}/tables/realism.csv",
        f"{RES}/figures/realism.png",
    ]
    out += model_files()
    if {"patchmlp", "patchmlp_retrained"} & set(config["predictors"]):
        out.append(f"{RES}/models/loss_curve.png")
    out += [f"{RES}/figures/{name}.png" for name in FIGURES]
    if MIRROR_AWARE & set(config["controllers"]):
        out.append(f"{RES}/tables/mirror_sensitivity.csv")
    if config["faults"]["enabled"]:  # the faults study (faults.smk)
        out += [f"{RES}/tables/faults.csv", f"{RES}/figures/faults.png"]
    return out


def faults_controller_files(wildcards=None):
    """The trained files of the control-aware controllers the study runs (faults.controllers)."""
    names = config["faults"]["controllers"]
    names = config["controllers"] if names is None else names
    return [f"{RES}/models/{c}.{CONTROL_LEARNING[c]}" for c in names if c in CONTROL_LEARNING]


def model_files(wildcards=None):
    files = []
    if {"patchmlp", "patchmlp_retrained"} & set(config["predictors"]):
        files.append(f"{RES}/models/patchmlp.pt")
    if "linear" in config["predictors"]:
        files.append(f"{RES}/models/linear.npz")
    if "patchmlp_retrained" in config["predictors"]:
        files.append(f"{RES}/models/retrained/plan.csv")  # the checkpoint runs before any segment job
    return files


#: control-aware learning variants and the file each trains (train_control rule)
CONTROL_LEARNING = {
    "feedforward_neural": "pt",
    "feedforward_neural_robust": "pt",
    "patchmlp_control": "pt",
    "feedforward_robust": "npz",
}


#: controllers built to cope with a wrong mirror model: with any of them configured, the workflow
#: makes the sensitivity table of every feedforward variant (rule mirror_sensitivity)
MIRROR_AWARE = {"feedforward_robust", "feedforward_neural", "feedforward_neural_robust", "feedforward_identified"}


def control_model_files(wildcards=None):
    """The trained files of the control-aware controllers the config lists."""
    return [f"{RES}/models/{c}.{CONTROL_LEARNING[c]}" for c in config["controllers"] if c in CONTROL_LEARNING]


def control_training_inputs(wildcards):
    """index and pid.json; patchmlp_control starts from the trained forecaster."""
    inputs = {"index": f"{RES}/data/index.csv", "pid": f"{RES}/control/pid.json"}
    if wildcards.variant == "patchmlp_control":
        inputs["forecaster"] = f"{RES}/models/patchmlp.pt"
    return inputs


def segment_models(wildcards):
    """Models a segment needs: the trained forecasters, the control-aware controllers' files, and
    the retrained Patch-MLP in force for it."""
    files = model_files() + control_model_files()
    if "patchmlp_retrained" in config["predictors"]:
        plan_path = checkpoints.retrain_plan.get().output.plan
        plan = pd.read_csv(plan_path, dtype={"segment_id": str, "model_from": str}, keep_default_na=False)
        row = plan[plan["segment_id"] == wildcards.seg]
        files.append(plan_path)
        if len(row) and row.iloc[0]["model_from"]:
            files.append(f"{RES}/models/retrained/{row.iloc[0]['model_from']}.pt")
    return files


def segment_batches():
    """Batch id -> segment ids: the index's segments in its order, workflow.segments_per_job to a batch."""
    ids = segment_ids()
    n = int(config["workflow"]["segments_per_job"])
    return {f"{k:03d}": ids[i:i + n] for k, i in enumerate(range(0, len(ids), n))}


def batch_segments(wildcards):
    return segment_batches()[wildcards.batch]


def batch_manifest(batch):
    return f"{RES}/simulate/batches/{batch}.json"


def simulated(kind=None, role=None):
    """Input function: the manifests of the simulate batches holding the segments (of ``role``).

    One simulate job writes forecasts/<id>.npz, simulate/<id>.npz/.csv and simulate/events/<id>.csv
    of every segment of its batch and then its manifest, so a rule that reads those per-segment
    files depends on the manifests (``kind`` names the file it reads, for the reader).
    """
    def files(wildcards):
        wanted = set(segment_ids(role))
        return [batch_manifest(b) for b, ids in segment_batches().items() if wanted & set(ids)]

    return files


def batch_inputs(wildcards):
    """A batch's segment files (so a change to one segment's data reruns its batch only) and models."""
    ids = batch_segments(wildcards)
    index_path = checkpoints.prepare.get().output.index
    index = pd.read_csv(index_path, dtype={"segment_id": str, "file": str}).set_index("segment_id")
    paths = [os.path.join(os.path.dirname(index_path), f) for f in index.loc[ids, "file"]]
    models = []
    for seg in ids:
        models += [m for m in segment_models(SimpleNamespace(seg=seg)) if m not in models]
    return {"segments": paths, "models": models}




def dataset_dir(index_path):
    """results/<name> from results/<name>/data/index.csv."""
    return os.path.dirname(os.path.dirname(index_path))


def sibling(path, name):
    """results/<name>/<name2> from any results/<name>/<folder>/<file>."""
    return os.path.join(os.path.dirname(os.path.dirname(path)), name)


def measured_latency_input(wildcards):
    """The benchmark whose streaming p99 latency replaces model_latency_ms, when asked for."""
    return ["results/bench/bench.json"] if config["control"]["use_measured_latency"] else []


def measured_latency_arg(bench):
    """``--model-latency-ms <streaming p99>`` from the benchmark, or nothing."""
    if not bench:
        return ""
    with open(bench[0]) as f:
        return f"--model-latency-ms {json.load(f)['streaming']['latency_p99_ms']:.6f}"


# Where fetch downloads to and prepare reads from: data.path when set (rodare: the download
# folder), else results/<name>/raw. fetch's output is the folder's manifest.json (written
# last), not the folder itself, so Snakemake never deletes a user's data folder before a rerun.
RAW = (config["data"]["path"] or f"{RES}/raw") if config["data"]["source"] == "rodare" else f"{RES}/raw"


def prepare_input(wildcards):
    """rodare: fetch's manifest; local: the recordings folder; synthetic: nothing."""
    source = config["data"]["source"]
    if source == "rodare":
        return {"raw": f"{RAW}/manifest.json"}
    if source == "local":
        return {"raw": config["data"]["path"]}
    return {}


def prepare_raw_arg(wildcards, input):
    """``--raw <folder>`` for rodare and local, nothing for synthetic."""
    source = config["data"]["source"]
    if source == "rodare":
        return f"--raw {shlex.quote(RAW)}"
    if source == "local":
        return f"--raw {shlex.quote(str(input.raw))}"
    return ""
