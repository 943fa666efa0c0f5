"""From simulation to the test bench: controller bundles, the real-time service and replay.

* :mod:`.manifest`: the bundle's ``manifest.json`` (the contract a real-time computer implements), its
  JSON schema (package data ``manifest.schema.json``) and validation;
* :mod:`.export`: one bundle per configured controller from a results folder;
* :mod:`.onnx_export`: the Patch-MLP (min-max scaler folded in) as ONNX, checked with onnxruntime;
* :mod:`.frame`: the binary wire format of one sensor frame and one command;
* :mod:`.runtime`: per-sample controllers built from a bundle only (no training code, no results);
* :mod:`.service`: the ZeroMQ real-time loop (``predictive-pointing serve``);
* :mod:`.replay`: a recorded segment through a running service (``predictive-pointing replay``).

See docs/bench.md.
"""
