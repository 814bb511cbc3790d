"""The experiments of Platt, Fagg & Grupen (ICRA 2003) §5.

Run them with ``python -m drake_wbgrasp.experiments --help``; `run` is the same
from Python. `drake_wbgrasp.experiments.analysis` tests the paper's claims on
the results and needs no drake.
"""

from drake_wbgrasp.experiments.cli import main, run

__all__ = ["main", "run"]
