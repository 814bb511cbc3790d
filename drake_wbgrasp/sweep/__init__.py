"""The experiments over a grid of scenario fields: `python -m drake_wbgrasp.sweep`.

Run it with ``python -m drake_wbgrasp.sweep --help`` (docs/sweep.md); from
Python, `run_sweep` (in `runner`). Each point of the grid is a normal results
folder written by `drake_wbgrasp.experiments.runner.run`; the sweep adds one
row per point to sweep.csv and sweep.json, and sweep.png. The modules, by job:

    cli      the command line (`main`).
    grid     --grid options, their product, each point as a YAML layer, slugs.
    runner   plan (every point checked) and execute a sweep (`run_sweep`).
    record   the sweep's manifest and lock, complete points, resume, overwrite.
    table    sweep.csv and sweep.json: a row per point, from its folder.
    figure   sweep.png.

Importing the package needs no drake; checking and running points do.
"""

from drake_wbgrasp.sweep.cli import main

__all__ = ["main"]
