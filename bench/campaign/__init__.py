"""Campaigns: Monte Carlo dispersions and parameter sweeps over one scenario, run on Dask.

`spec` reads a campaign (command line or campaign file) and refuses a bad one before
any run; `dispersions` draws each member's values from the campaign seed and the run
index only; `applied` reads the values back from what was built; `execute` runs the
members as Dask tasks; `results` owns the campaign folder (manifest, per-run rows,
runs.parquet, resume); `report` writes the campaign report, the expectations and
their JUnit XML; `cli` is the `cubesat-bench campaign` command.
"""
