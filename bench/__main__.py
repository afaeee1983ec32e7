"""`python -m bench` is the `cubesat-bench` command."""

from bench.cli import main

raise SystemExit(main())
