"""Where a model runs: the one reading of ``model.device`` (``auto | cpu | cuda``).

Training, batch inference and forecasting all call :func:`resolve_device`, so the key
means the same everywhere: ``cpu`` always runs on the CPU; ``cuda`` (or ``cuda:<n>``)
runs on that GPU and is an error where torch sees none (asked for explicitly, so a silent
CPU run would hide a broken install); ``auto`` takes the first CUDA device when torch sees
one, else the CPU.
"""

from __future__ import annotations

import re

from ..config import schema_default
from ..errors import ConfigError

#: values ``model.device`` may take (the schema's enum; ``cuda:<n>`` is accepted too)
CHOICES = ("auto", "cpu", "cuda")


def resolve_device(device: str = schema_default("model.device")):
    """The :class:`torch.device` that ``model.device`` = ``device`` names (see module doc)."""
    import torch

    name = str(device).strip().lower()
    if name == "cpu":
        return torch.device("cpu")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    m = re.fullmatch(r"cuda(?::(\d+))?", name)
    if m is None:
        raise ConfigError(f"model.device: expected one of {', '.join(CHOICES)} (or cuda:<n>), got {device!r}")
    if not torch.cuda.is_available():
        raise ConfigError(
            f"model.device is {device!r} but torch {torch.__version__} sees no CUDA device"
            " (set model.device: auto to fall back to the CPU, or cpu)"
        )
    if m.group(1) is not None and int(m.group(1)) >= torch.cuda.device_count():
        raise ConfigError(
            f"model.device is {device!r} but torch sees only {torch.cuda.device_count()} CUDA device(s)"
        )
    return torch.device(name)


__all__ = ["CHOICES", "resolve_device"]
