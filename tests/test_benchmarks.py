"""Benchmark: every section runs in quick mode (none skipped) and reports sane, consistent
numbers (positive timings, ratios from the reported times, ordered percentiles, the plain and
the fast way agreeing); the skip paths give a "skipped" entry with its reason; JSON and
Markdown say the same."""

import json
import math
import sys

import numpy as np
import pytest
import torch

from predictive_pointing import benchmarks as bench
from predictive_pointing.config import load_config
from predictive_pointing.errors import ConfigError
from predictive_pointing.stages import bench as stage

torch.set_num_threads(1)

REPEATS = 2
SECTIONS = ("batch_inference", "training", "time_to_quality", "streaming", "controller", "adaptation")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """One quick run of every default section: (results returned, bench.json, bench.md)."""
    out = tmp_path_factory.mktemp("bench")
    cfg = {"model": {"threads": 1}, "data": {"synthetic": {"ts_ms": 0.244}}}
    res = bench.run_bench(cfg, out, quick=True, repeats=REPEATS)
    return res, json.loads((out / "bench.json").read_text()), (out / "bench.md").read_text()


def _positive(*xs):
    for x in xs:
        assert isinstance(x, float) and math.isfinite(x) and x > 0, x


def _ran(data, key):
    """The section ``key`` of ``data``: present and not skipped."""
    assert key in data, f"section {key} missing"
    sec = data[key]
    assert "skipped" not in sec, f"section {key} skipped: {sec['skipped']}"
    return sec


# ----------------------------------------------------------------------------- quick run, every section
def test_quick_bench_writes_json_equal_to_the_result(quick):
    res, data, _ = quick
    assert data["quick"] is True and data["repeats"] == REPEATS and data["ts_s"] == pytest.approx(0.244e-3)
    for key in SECTIONS:
        _ran(data, key)
    assert "training_quality" not in data and "workflow" not in data and "simulation" not in data  # not asked for
    m = data["machine"]
    for key in ("cpu", "usable_cores", "torch", "numpy", "scipy", "load_average_start", "load_average_end"):
        assert key in m
    assert len(m["load_average_start"]) == 3 and len(m["load_average_end"]) == 3
    assert m["torch_threads_batch"] == 1 and m["torch_threads_streaming"] == 1 and m["usable_cores"] >= 1
    # quick sizes: the small model
    assert (data["model"]["window"], data["model"]["patch"], data["model"]["d_model"]) == (200, 20, 32)
    assert data["model"]["n_parameters"] > 0
    assert json.loads(json.dumps(res, default=list)) == data  # what it returns is what it wrote


def test_batch_section(quick):
    b = _ran(quick[1], "batch_inference")
    assert b["n_samples"] == 3000
    assert b["n_windows"] == 3000 - quick[1]["model"]["window"] + 1  # every full window
    assert len(b["plain_runs_s"]) == len(b["fast_runs_s"]) == REPEATS
    _positive(b["plain_s"], b["fast_s"], *b["plain_runs_s"], *b["fast_runs_s"])
    assert b["plain_s"] == pytest.approx(np.median(b["plain_runs_s"]))
    assert b["fast_s"] == pytest.approx(np.median(b["fast_runs_s"]))
    assert b["speedup"] == pytest.approx(b["plain_s"] / b["fast_s"])
    assert 0 <= b["max_abs_diff_scaled"] < 1e-4  # the fast path equals the plain one


def test_training_section(quick):
    t = _ran(quick[1], "training")
    assert t["n_samples"] == 2000 and t["epochs"] == 1 and t["threads"] == 1
    n_windows = t["plain"]["n_train_windows"]
    assert 0 < n_windows < t["n_samples"] and t["fast"]["n_train_windows"] == n_windows  # the same data
    for trainer in ("plain", "fast"):
        r = t[trainer]
        assert len(r["runs_windows_per_s"]) == min(REPEATS, 3)
        _positive(r["windows_per_s"], *r["runs_windows_per_s"])
        assert r["windows_per_s"] == pytest.approx(np.median(r["runs_windows_per_s"]))
        assert r["paper_epoch_s"] == pytest.approx(bench.PAPER_EPOCH_WINDOWS / r["windows_per_s"])
        assert r["paper_50_epochs_s"] == pytest.approx(bench.PAPER_EPOCHS * r["paper_epoch_s"])
    assert t["speedup"] == pytest.approx(t["fast"]["windows_per_s"] / t["plain"]["windows_per_s"])


def test_time_to_quality_section(quick):
    tt = _ran(quick[1], "time_to_quality")
    assert tt["epochs"] == 2 and tt["seconds"] == pytest.approx(2.0, abs=1e-3)
    _positive(tt["linear"]["val_mse"], tt["linear"]["fit_s"])
    assert tt["targets"] == {"linear": tt["linear"]["val_mse"], "plain_best": tt["plain"]["best_val_mse"]}
    for trainer in ("plain", "fast"):
        r = tt[trainer]
        points = [tuple(p) for p in r["points"]]
        assert len(points) == tt["epochs"] + 1  # epoch 0 = the initial weights
        assert points[0] == (r["init_elapsed_s"], r["init_val_mse"])
        assert points[1:] == list(zip(r["elapsed_s_per_epoch"], r["val_mse_per_epoch"]))
        times = [p[0] for p in points]
        assert times[0] > 0 and all(b > a for a, b in zip(times, times[1:])) and times[-1] <= r["total_s"] + 1e-9
        assert r["best_val_mse"] == min(p[1] for p in points) and points[r["best_epoch"]][1] == r["best_val_mse"]
        for name, target in tt["targets"].items():
            hit = r["time_to"][name]
            reached = [k for k, p in enumerate(points) if p[1] <= target]
            if reached:  # the first epoch at or below the target, and its time
                assert hit == {"seconds": points[reached[0]][0], "epoch": reached[0]}
            else:
                assert hit == {"seconds": None, "epoch": None}
    # the plain trainer reaches its own best by definition, at the epoch where it first had it
    assert tt["plain"]["time_to"]["plain_best"]["epoch"] == tt["plain"]["best_epoch"]


def test_streaming_section(quick):
    s = _ran(quick[1], "streaming")
    assert s["one_thread"] is True
    for name, steps in (("partitioned", 2000), ("plain_numpy", 500), ("plain_torch", 500)):
        q = s[name]
        assert q["steps"] == steps
        _positive(q["latency_p50_ms"], q["compute_mean_ms"], q["compute_p50_ms"])
        assert q["latency_p50_ms"] <= q["latency_p99_ms"] <= q["latency_p999_ms"] <= q["latency_max_ms"]
        assert q["compute_p50_ms"] <= q["compute_p99_ms"] <= q["compute_max_ms"]
        # compute = push + background >= latency = push, sample by sample
        assert q["compute_p50_ms"] >= q["latency_p50_ms"] and q["compute_max_ms"] >= q["latency_max_ms"]
    for backend in ("numpy", "torch"):
        p, q = s[f"plain_{backend}"], s["partitioned"]
        assert p["max_abs_diff"] < 1e-3  # the same forecasts as the plain matrix-vector product
        assert s[f"compute_ratio_vs_{backend}"] == pytest.approx(p["compute_mean_ms"] / q["compute_mean_ms"])
        assert s[f"latency_p99_ratio_vs_{backend}"] == pytest.approx(p["latency_p99_ms"] / q["latency_p99_ms"])
    # the partition covers the window's taps without gap or overlap
    taps = [lv["taps"] for lv in s["levels"]]
    assert taps[0][0] == s["direct_taps"] and taps[-1][1] == quick[1]["model"]["window"]
    assert all(a[1] == b[0] for a, b in zip(taps, taps[1:]))
    assert {lv["method"] for lv in s["levels"]} <= {"fft", "matmul"}
    # the contract keys the tune stage reads
    assert s["latency_p99_ms"] == s["partitioned"]["latency_p99_ms"]
    assert s["compute_mean_ms"] == s["partitioned"]["compute_mean_ms"]
    assert quick[0]["streaming"]["latency_p99_ms"] == s["latency_p99_ms"]
    # the deadline is the sample period; the neural feedforward streams through the same path
    q = s["partitioned"]
    assert q["deadline_ms"] == pytest.approx(quick[1]["ts_s"] * 1e3)
    assert 0.0 <= q["over_deadline_fraction"] <= 1.0
    assert (q["over_deadline_fraction"] == 0.0) == (q["compute_max_ms"] <= q["deadline_ms"])
    nf = s["neural_feedforward"]
    assert nf["lag"] == 4 and nf["steps"] == 500  # ceil((0.6 + 0.3) ms / 0.244 ms)
    assert nf["latency_p50_ms"] <= nf["latency_p99_ms"] and nf["compute_p50_ms"] >= nf["latency_p50_ms"]
    assert f"L = {nf['lag']}" in quick[2]


def test_controller_section(quick):
    c = _ran(quick[1], "controller")
    assert c["n_samples"] == 3000
    _positive(c["transfer_function_s"], c["per_sample_loop_s"])
    assert c["speedup"] == pytest.approx(c["per_sample_loop_s"] / c["transfer_function_s"])
    assert c["max_abs_diff"] < 1e-9  # the transfer function and the per-sample loop agree


def test_adaptation_section(quick):
    ad = _ran(quick[1], "adaptation")
    assert ad["n_samples"] == 3000 and ad["ts_s"] == pytest.approx(0.244e-3)
    assert set(ad["per_sample_s"]) == {"traditional", "feedforward", "feedforward_adaptive", "supervised"}
    _positive(*ad["per_sample_s"].values())
    for k, v in ad["per_sample_s"].items():
        assert ad["fraction_of_ts"][k] == pytest.approx(v / ad["ts_s"])


def test_markdown_reports_the_json_numbers(quick):
    _, data, md = quick
    f = bench._fmt
    assert md.startswith("# Benchmark") and "| section | quantity | plain | fast | ratio |" in md
    assert "skipped" not in md and "(quick mode: small sizes)" in md and f"Medians over {REPEATS} repeats" in md
    b, t, c, s = data["batch_inference"], data["training"], data["controller"], data["streaming"]
    rows = md.splitlines()
    assert (f"| batch inference | {b['n_windows']} windows ({b['n_samples']} samples), s | {f(b['plain_s'])} | "
            f"{f(b['fast_s'])} | {f(b['speedup'], 'x')} |") in rows
    assert (f"| training | windows / s | {f(t['plain']['windows_per_s'])} | {f(t['fast']['windows_per_s'])} | "
            f"{f(t['speedup'], 'x')} |") in rows
    assert (f"| controller ({c['n_samples']} samples) | s (per-sample loop vs transfer function) | "
            f"{f(c['per_sample_loop_s'])} | {f(c['transfer_function_s'])} | {f(c['speedup'], 'x')} |") in rows
    q, pl = s["partitioned"], s["plain_numpy"]
    assert (f"| streaming (numpy matvec vs partitioned) | latency p99, ms | {f(pl['latency_p99_ms'])} | "
            f"{f(q['latency_p99_ms'])} | {f(s['latency_p99_ratio_vs_numpy'], 'x')} |") in rows
    assert "time to quality" in md and f"({f(data['time_to_quality']['targets']['linear'])})" in md
    assert "adaptation (3000 samples, one thread)" in md


# ----------------------------------------------------------------------------- the skip paths
@pytest.fixture(scope="module")
def small_model():
    from predictive_pointing.model.patch_mlp import PatchMLP

    torch.manual_seed(0)
    return PatchMLP(bench._model_config(load_config({}), quick=True)).eval()


def test_batch_is_skipped_without_the_plain_path(monkeypatch, small_model):
    res = bench.bench_batch(small_model, 600, 2)
    assert "skipped" not in res and res["max_abs_diff_scaled"] < 1e-4  # it runs where the plain path is there
    monkeypatch.setattr(bench, "_plain_batch", lambda model, scaled: None)
    res = bench.bench_batch(small_model, 600, 2)
    assert res["skipped"] == "model/infer.py (plain path) not available"
    assert set(res) == {"skipped", "fast_s"} and res["fast_s"] > 0  # the fast way was still timed


def test_training_and_controller_are_skipped_without_their_modules(monkeypatch, small_model):
    cfg = load_config({})
    monkeypatch.setitem(sys.modules, "predictive_pointing.model.train", None)  # import fails: ImportError
    res = bench.bench_training(small_model.cfg, 0.244e-3, 600, 1, 1)
    assert set(res) == {"skipped"} and res["skipped"].startswith("model/train.py not available (")
    monkeypatch.setitem(sys.modules, "predictive_pointing.control.closed_loop", None)
    res = bench.bench_controller(cfg, 0.244e-3, 600, 1)
    assert set(res) == {"skipped"} and res["skipped"].startswith("control.closed_loop not available (")
    monkeypatch.undo()
    res = bench.bench_controller(cfg, 0.244e-3, 600, 1)  # with the module: it runs
    assert "skipped" not in res and res["n_samples"] == 600 and res["max_abs_diff"] < 1e-9


def test_markdown_of_skipped_sections(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "_plain_batch", lambda model, scaled: None)
    monkeypatch.setitem(sys.modules, "predictive_pointing.control.closed_loop", None)
    res = bench.run_bench({"model": {"threads": 1}}, tmp_path, quick=True, repeats=1, sections=("batch", "controller"))
    assert set(res) & set(SECTIONS) == {"batch_inference", "controller"}
    assert res["batch_inference"]["skipped"] == "model/infer.py (plain path) not available"
    assert res["controller"]["skipped"].startswith("control.closed_loop not available")
    md = (tmp_path / "bench.md").read_text().splitlines()
    assert "| batch inference | skipped: model/infer.py (plain path) not available | | | |" in md
    assert f"| controller | skipped: {res['controller']['skipped']} | | | |" in md
    assert json.loads((tmp_path / "bench.json").read_text())["controller"] == res["controller"]
    # a skipped training section is reported the same way
    text = bench.to_markdown({**res, "training": {"skipped": "model/train.py not available (x)"}})
    assert "| training | skipped: model/train.py not available (x) | | | |" in text.splitlines()


def test_first_reach_known_answers():
    points = [(1.0, 5.0), (2.0, 3.0), (3.5, 1.0)]
    assert bench._first_reach(points, 3.0) == {"seconds": 2.0, "epoch": 1}
    assert bench._first_reach(points, 6.0) == {"seconds": 1.0, "epoch": 0}
    assert bench._first_reach(points, 0.5) == {"seconds": None, "epoch": None}
    p = {"time_to": {"linear": {"seconds": 4.0}}}
    assert bench._ratio_t(p, {"time_to": {"linear": {"seconds": 2.0}}}, "linear") == 2.0
    assert bench._ratio_t(p, {"time_to": {"linear": {"seconds": None}}}, "linear") is None
    assert bench._ratio(3.0, 1.5) == 2.0 and bench._ratio(3.0, 0.0) is None


# ----------------------------------------------------------------------------- stage, optional sections
def test_stage_cli_help_and_quick_run(tmp_path, capsys):
    import argparse

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="stage")
    stage.add_parser(sub)
    args = parser.parse_args(["bench", "--config", '{"model": {"threads": 1}}', "--out", str(tmp_path), "--quick",
                              "--repeats", "1", "--sections", "streaming,controller"])
    assert args.func(args) == 0
    assert str(tmp_path / "bench.json") in capsys.readouterr().out
    data = json.loads((tmp_path / "bench.json").read_text())
    assert set(data) & set(SECTIONS) == {"streaming", "controller"}  # only the sections asked for
    assert data["quick"] is True and data["repeats"] == 1
    _positive(_ran(data, "controller")["transfer_function_s"], _ran(data, "streaming")["latency_p99_ms"])
    md = (tmp_path / "bench.md").read_text()
    assert "| controller (3000 samples)" in md and "streaming (torch matvec vs partitioned)" in md
    with pytest.raises(ConfigError, match="unknown section"):
        stage.main(None, str(tmp_path), quick=True, sections=("batch", "nonsense"))
    with pytest.raises(ConfigError, match="repeats"):
        stage.main(None, str(tmp_path), quick=True, repeats=0)


def test_trainer_quality_section_and_subset(tmp_path):
    """The plain-vs-fast training comparison runs (quick sizes) and reports both trainers."""
    from predictive_pointing.stages.bench import main

    res = main(None, str(tmp_path), quick=True, repeats=1, trainer_quality_s=2.0, sections=("controller",))
    tq = res["training_quality"]
    assert tq["epochs"] == 2 and tq["seconds"] == 2.0 and tq["n_samples"] == round(2.0 / 0.244e-3)
    for trainer in ("plain", "fast"):
        r = tq[trainer]
        _positive(r["best_val_mse"], r["total_s"])
        assert len(r["val_mse_per_epoch"]) == 2 and 0 <= r["best_epoch"] <= 2
        assert r["best_val_mse"] <= min(r["val_mse_per_epoch"])
    assert tq["val_mse_ratio_fast_over_plain"] == tq["fast"]["best_val_mse"] / tq["plain"]["best_val_mse"]
    assert tq["speedup"] == pytest.approx(tq["plain"]["total_s"] / tq["fast"]["total_s"])
    assert "batch_inference" not in res and "controller" in res
    md = (tmp_path / "bench.md").read_text()
    assert "training quality" in md and "best validation MSE" in md
    assert f"{bench._fmt(tq['speedup'], 'x')} |" in md
    assert json.loads((tmp_path / "bench.json").read_text())["training_quality"]["epochs"] == 2


def test_adaptation_cost_section():
    """The adaptive controllers' and the supervisor's CPU per sample, against Ts."""
    from predictive_pointing.benchmarks import bench_adaptation

    res = bench_adaptation({}, 20000)
    per = res["per_sample_s"]
    assert set(per) == {"traditional", "feedforward", "feedforward_adaptive", "supervised"}
    assert all(v > 0 for v in per.values())
    assert res["fraction_of_ts"]["supervised"] == pytest.approx(per["supervised"] / res["ts_s"])
    assert res["n_samples"] == 20000


def test_workflow_section_times_a_workflow(tmp_path):
    """workflow_run runs snakemake in the given folder from empty results; no Snakefile: a ConfigError."""
    import yaml

    work = tmp_path / "wf"
    (work / "results" / "bench_workflow").mkdir(parents=True)
    (work / "results" / "bench_workflow" / "stale.txt").write_text("from an earlier run")
    (work / "Snakefile").write_text(
        'rule all:\n    output: "results/" + config["data"]["name"] + "/done.txt"\n'
        '    shell: "sleep 0.2; echo {config[data][name]} > {output}"\n')
    configfile = tmp_path / "c.yaml"
    configfile.write_text(yaml.safe_dump({"data": {"name": "mine"}}))
    res = bench.workflow_run(configfile, cores=1, workdir=work, timeout_s=120)
    assert res["returncode"] == 0, res["stderr_tail"]
    assert res["workdir"] == str(work.resolve()) and res["cores"] == 1
    assert res["results"] == str(work.resolve() / "results" / "bench_workflow")
    # the run went to results/bench_workflow (data.name overridden), started from empty
    assert (work / "results" / "bench_workflow" / "done.txt").read_text().strip() == "bench_workflow"
    assert not (work / "results" / "bench_workflow" / "stale.txt").exists()
    assert res["wall_s"] >= 0.2 and res["peak_rss_children_mb"] > 0
    with pytest.raises(ConfigError, match="no Snakefile"):
        bench.workflow_run(configfile, workdir=tmp_path / "empty")


def test_round_trip_section(tmp_path_factory):
    """Every exported bundle served and replayed: ordered percentiles, no frame lost, a markdown row each."""
    from tiny_bundle import build

    _, res = build(tmp_path_factory.getbasetemp() / "deploy")
    rt = bench.bench_round_trip(res / "export", 2.44e-4, 300, pace="asap")
    assert {"traditional", "feedforward"} <= set(rt["controllers"])
    for r in rt["controllers"].values():
        assert r["frames"] == 300 and r["lost"] == 0
        assert 0 < r["rtt_p50_ms"] <= r["rtt_p99_ms"] <= r["rtt_p999_ms"] and r["compute_p99_ms"] > 0
    machine = {**bench.machine_facts(1), "load_average_end": [0.0, 0.0, 0.0]}
    md = bench.to_markdown({"round_trip": rt, "machine": machine, "repeats": 1, "quick": True})
    assert md.count("round trip over loopback ZeroMQ") == len(rt["controllers"])


def test_stage_round_trip_of_bundles(tmp_path, tmp_path_factory):
    """--bundles: every bundle in the folder served and replayed; the section names have one home."""
    import argparse
    import shutil

    from predictive_pointing.benchmarks import SECTIONS as HOME
    from tiny_bundle import build

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="stage")
    stage.add_parser(sub)
    args = parser.parse_args(["bench", "--bundles", "x", "--sections", "lqg"])
    assert args.bundles == "x" and args.sections == "lqg"  # every section of benchmarks.SECTIONS is accepted
    assert "lqg" in HOME
    with pytest.raises(ConfigError, match="manifest.json"):
        stage.main(None, str(tmp_path), quick=True, sections=("controller",), bundles_of=tmp_path)
    _, res = build(tmp_path_factory.getbasetemp() / "deploy")
    bundles = tmp_path / "bundles"
    for name in ("traditional", "lqg"):
        shutil.copytree(res / "export" / name, bundles / name)
    out = stage.main(None, str(tmp_path / "out"), quick=True, repeats=1, sections=("controller",), bundles_of=bundles)
    rt = out["round_trip"]["controllers"]
    assert set(rt) == {"traditional", "lqg"}
    for r in rt.values():
        assert r["frames"] == 2000 and r["lost"] == 0
        assert r["compute_p50_ms"] <= r["compute_p99_ms"] <= r["compute_p999_ms"]
    assert "round trip over loopback ZeroMQ" in (tmp_path / "out" / "bench.md").read_text()
