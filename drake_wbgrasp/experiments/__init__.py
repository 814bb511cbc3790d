"""The experiments of Platt, Fagg & Grupen (ICRA 2003) section 5.

Run them with ``python -m drake_wbgrasp.experiments --help``; `run` is the same
from Python (on local worker processes, or on a Dask cluster with ``dask=``:
see docs/scaling.md). An interrupted run is finished with ``--resume``
(``resume=True``). The modules, by job:

    cli          the command line (`main`).
    runner       plan and execute a run (`run`).
    records      the run's record in its folder, resume, probes.csv, trials.csv.
    columns      the CSV files' columns.
    executors    where trials run: in process, local worker pool, Dask.
    simulation   the trial runners and the checks only the simulation makes.
    analysis     results as rows and trajectories, and their statistics.
    claims       the paper's claims C1..C6: one registry, a test each.
    figures      the paper's Figures 3 and 4, and a comparison.
    report       summary.json and report.md.
    compare      two results folders side by side (`python -m ...compare A B`).

Importing the package needs no drake; loading a scenario and running trials
do (`simulation`, `drake_wbgrasp.scenario.schema`).
"""

from drake_wbgrasp.experiments.cli import main
from drake_wbgrasp.experiments.runner import run
from drake_wbgrasp.scenario.errors import InputError

__all__ = ["InputError", "main", "run"]
