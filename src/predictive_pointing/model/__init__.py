"""The paper's Patch-MLP forecaster, its exact linear front end, training and inference."""

from .patch_mlp import PatchMLP, PatchMLPConfig

__all__ = ["PatchMLP", "PatchMLPConfig"]
