"""What the sweep's Snakemake rules ask about a point: its config, folders and arguments.

``workflow/rules/sweep.smk`` holds rules only (Snakemake's linter wants helpers out of
rule files); it builds one :class:`SweepPlan` from the run's config and calls it from
its input functions and params. The table is read on first use, so a run that does not
ask for the sweep never reads it.
"""

from __future__ import annotations

import functools
import json
import shlex

from . import points as sweep_points

#: config sections a point's simulation and evaluation read
SIM_SECTIONS = ("model", "linear", "predictors", "controllers", "control", "metrics", "diagnostics")
#: file of each trained predictor in a models folder
MODEL_FILES = {"patchmlp": "patchmlp.pt", "linear": "linear.npz"}
LATENCY_KEY = "control.model_latency_ms"


class SweepPlan:
    """The sweep of ``config["sweep"]["table"]`` for the results folder ``res`` (``results/<name>``)."""

    def __init__(self, config: dict, res: str):
        self.config = config
        self.res = res
        self.sweep = f"{res}/sweep"

    @functools.cached_property
    def table(self) -> dict[str, dict]:
        """``{point name: {dotted key: value}}`` in table order."""
        return sweep_points.read_points(self.config["sweep"]["table"])

    @property
    def names(self) -> list[str]:
        return list(self.table)

    @functools.cache
    def point_config(self, point: str) -> dict:
        """The run's config with the point's keys set (validated)."""
        if point not in self.table:
            raise KeyError(f"{self.config['sweep']['table']}: no sweep point {point!r}")
        return sweep_points.apply(self.config, self.table[point])

    def horizon(self, point: str) -> int:
        return int(self.point_config(point)["model"]["horizon"])

    @property
    def controllers(self) -> list[str]:
        """Every controller compared with the traditional PID (one heat map each)."""
        return list(dict.fromkeys([*self.config["predictors"], "oracle", *self.config["controllers"]]))

    def models_dir(self, horizon) -> str:
        """``results/<name>/models`` for the run's horizon (shared with `all`), else ``sweep/models/horizon~<h>``."""
        if int(horizon) == int(self.config["model"]["horizon"]):
            return f"{self.res}/models"
        return f"{self.sweep}/models/horizon~{int(horizon)}"

    def model_files(self, horizon) -> list[str]:
        folder = self.models_dir(horizon)
        return [f"{folder}/{MODEL_FILES[p]}" for p in self.config["predictors"] if p in MODEL_FILES]

    def forecasts_dir(self, horizon) -> str:
        return f"{self.sweep}/forecasts/horizon~{int(horizon)}"

    def point_forecasts(self, point: str, segment_ids) -> list[str]:
        """The forecasts of the point's horizon for ``segment_ids`` (shared by every point with that horizon)."""
        folder = self.forecasts_dir(self.horizon(point))
        return [f"{folder}/{s}.npz" for s in segment_ids]

    def point_json(self, point: str, sections=SIM_SECTIONS) -> str:
        """Sections of the point's config as one shell-quoted JSON object (tracked as params)."""
        cfg = self.point_config(point)
        return shlex.quote(json.dumps({s: cfg[s] for s in sections}, sort_keys=True))

    def horizon_json(self, horizon, sections) -> str:
        """Config sections with ``model.horizon`` set (shell-quoted JSON), for the per-horizon rules."""
        cfg = sweep_points.apply(self.config, {"model.horizon": int(horizon)})
        return shlex.quote(json.dumps({s: cfg[s] for s in sections}, sort_keys=True))

    def params_json(self, point: str) -> str:
        return shlex.quote(json.dumps(self.table[point], sort_keys=True))

    def sets_latency(self, point: str) -> bool:
        """True when the table sets the model latency (then the measured one is not used)."""
        return LATENCY_KEY in self.table[point]

    def latency_arg(self, point: str) -> str:
        """``--model-latency-ms`` of the point when the table sets it, else empty."""
        if not self.sets_latency(point):
            return ""
        return f"--model-latency-ms {float(self.table[point][LATENCY_KEY]):.6f}"

    def point_dirs(self) -> list[str]:
        return [f"{self.sweep}/{p}" for p in self.table]
