"""predictive-pointing: predictive beam-pointing stabilisation of high-power lasers.

Reproduces "Patch-MLP-Based Predictive Control: Simulation of Upstream Pointing
Stabilization for PHELIX Laser System" as a Snakemake workflow and goes beyond it.
"""

__version__ = "0.1.0"
