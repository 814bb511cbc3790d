"""The experiments of Platt, Fagg & Grupen (ICRA 2003) §5.

Run them with ``python -m drake_wbgrasp.experiments --help``; `run` is the same
from Python (on local worker processes, or on a Dask cluster with ``dask=``:
see docs/scaling.md). An interrupted run is finished with ``--resume``
(``resume=True``). `drake_wbgrasp.experiments.analysis` tests the paper's
claims on the results and needs no drake.
"""

from drake_wbgrasp.experiments.cli import InputError, main, run

__all__ = ["InputError", "main", "run"]
