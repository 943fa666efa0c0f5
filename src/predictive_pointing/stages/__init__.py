"""Pipeline stages: each module registers one CLI subcommand and has a plain ``main``."""
