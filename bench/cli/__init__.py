"""The `cubesat-bench` command: its subcommands (`run`, `replay`, `validate`, `env`, `model`, ...)."""

from bench.cli.main import main

__all__ = ["main"]
