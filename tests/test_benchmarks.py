"""Benchmark quick mode: runs, writes valid JSON and Markdown with the expected keys."""

import json

import pytest
import torch

from predictive_pointing import benchmarks as bench
from predictive_pointing.stages import bench as stage

torch.set_num_threads(1)


def test_quick_bench_writes_json_and_markdown(tmp_path):
    cfg = {"model": {"threads": 1}, "data": {"synthetic": {"ts_ms": 0.244}}}
    res = bench.run_bench(cfg, tmp_path, quick=True, repeats=1)
    data = json.loads((tmp_path / "bench.json").read_text())
    assert data["quick"] is True and data["repeats"] == 1
    for key in ("machine", "batch_inference", "training", "streaming", "controller"):
        assert key in data
    for key in ("cpu", "usable_cores", "torch", "numpy", "load_average_start", "load_average_end"):
        assert key in data["machine"]
    b = data["batch_inference"]
    if "skipped" not in b:
        assert {"plain_s", "fast_s", "speedup", "n_windows"} <= set(b)
        assert b["max_abs_diff_scaled"] < 1e-4  # the fast path equals the plain one
    s = data["streaming"]
    assert {"latency_p99_ms", "compute_mean_ms", "partitioned", "plain_numpy", "plain_torch"} <= set(s)
    assert {"latency_p50_ms", "latency_p99_ms", "compute_mean_ms"} <= set(s["partitioned"])
    assert s["plain_numpy"]["max_abs_diff"] < 1e-3 and s["plain_torch"]["max_abs_diff"] < 1e-3
    t = data["training"]
    if "skipped" not in t:
        assert {"windows_per_s", "paper_epoch_s", "paper_50_epochs_s"} <= set(t["plain"])
        assert "speedup" in t
    tt = data["time_to_quality"]
    assert tt["epochs"] == 2 and tt["linear"]["val_mse"] > 0
    assert tt["targets"] == {"linear": tt["linear"]["val_mse"], "plain_best": tt["plain"]["best_val_mse"]}
    for trainer in ("plain", "fast"):
        r = tt[trainer]
        assert len(r["points"]) == 3 and {"linear", "plain_best"} <= set(r["time_to"])
    # the plain trainer reaches its own best by definition, at the epoch where it had it
    assert tt["plain"]["time_to"]["plain_best"]["epoch"] <= tt["plain"]["best_epoch"]
    assert "time to quality" in (tmp_path / "bench.md").read_text()
    c = data["controller"]
    if "skipped" not in c:
        assert {"transfer_function_s", "per_sample_loop_s", "speedup"} <= set(c)
    md = (tmp_path / "bench.md").read_text()
    assert md.startswith("# Benchmark") and "| section | quantity | plain | fast | ratio |" in md
    assert "streaming" in md and "batch inference" in md
    assert res["streaming"]["latency_p99_ms"] == s["latency_p99_ms"]


def test_first_reach_known_answers():
    points = [(1.0, 5.0), (2.0, 3.0), (3.5, 1.0)]
    assert bench._first_reach(points, 3.0) == {"seconds": 2.0, "epoch": 1}
    assert bench._first_reach(points, 6.0) == {"seconds": 1.0, "epoch": 0}
    assert bench._first_reach(points, 0.5) == {"seconds": None, "epoch": None}
    p = {"time_to": {"linear": {"seconds": 4.0}}}
    assert bench._ratio_t(p, {"time_to": {"linear": {"seconds": 2.0}}}, "linear") == 2.0
    assert bench._ratio_t(p, {"time_to": {"linear": {"seconds": None}}}, "linear") is None


def test_stage_cli_help_and_quick_run(tmp_path, capsys):
    import argparse

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="stage")
    stage.add_parser(sub)
    args = parser.parse_args(["bench", "--config", '{"model": {"threads": 1}}', "--out", str(tmp_path), "--quick",
                              "--repeats", "1"])
    assert args.func(args) == 0
    assert (tmp_path / "bench.json").is_file() and (tmp_path / "bench.md").is_file()
    assert str(tmp_path / "bench.json") in capsys.readouterr().out


def test_trainer_quality_section_and_subset(tmp_path):
    """The plain-vs-fast training comparison runs (quick sizes) and reports both trainers."""
    import json

    from predictive_pointing.stages.bench import main

    res = main(None, str(tmp_path), quick=True, repeats=1, trainer_quality_s=2.0, sections=("controller",))
    tq = res["training_quality"]
    assert tq["plain"]["best_val_mse"] > 0 and tq["fast"]["best_val_mse"] > 0
    assert tq["val_mse_ratio_fast_over_plain"] == tq["fast"]["best_val_mse"] / tq["plain"]["best_val_mse"]
    assert "batch_inference" not in res and "controller" in res
    md = (tmp_path / "bench.md").read_text()
    assert "training quality" in md and "best validation MSE" in md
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
