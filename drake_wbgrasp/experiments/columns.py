"""The columns of probes.csv and trials.csv, and how their cells are written.

probes.csv has the columns of PROBE_COLUMNS: the experiment, the trial and
a probe row's fields (`trial.result.PROBE_ROW_KEYS`: add a field there and to
the logger's probe row). trials.csv's columns flow
from the results: TRIAL_LEADING_COLUMNS, then every initial-condition key,
then every physics key, then every outcome key (in the order the results
first name them), then TIMING_COLUMNS, the only cells that differ between runs of one scenario.
"""

from __future__ import annotations

import csv
import io
import numbers
from collections.abc import Mapping, Sequence

from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.trial.result import PROBE_ROW_KEYS

#: The columns of probes.csv, in order: the experiment, the trial, then a
#: probe row's fields (`trial.result.PROBE_ROW_KEYS`, the one place they are
#: named; `trial.logger.probe_row` writes them).
PROBE_COLUMNS = ("experiment", "trial", *PROBE_ROW_KEYS)

#: trials.csv's first columns.
TRIAL_LEADING_COLUMNS = ("experiment", "trial", "status", "message")
#: trials.csv's last columns: wall-clock times, s.
TIMING_COLUMNS = ("wall_s",)


def cell(value) -> str:
    """A CSV cell: floats as '%.9g' (stable across runs), None as empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return "%.9g" % float(value)
    return str(value)


def csv_rows_text(rows: Sequence[Sequence]) -> str:
    """The rows as CSV text, each cell through `cell`."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(
        [cell(value) for value in row] for row in rows)
    return buffer.getvalue()


def csv_text(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    """A CSV file's text: the header, then the rows."""
    return csv_rows_text([header, *rows])


def job_sort_key(key: tuple[str, int]) -> tuple[int, int]:
    """The files' order: experiments as the paper orders them, then trials."""
    return EXPERIMENTS.index(key[0]), int(key[1])


def probe_rows(result: Mapping) -> list[list]:
    """One trial's rows of probes.csv, by probe."""
    probes = sorted(result.get("probes") or [], key=lambda probe: int(probe["probe"]))
    return [
        [result["experiment"], result["trial"]]
        + [probe.get(column) for column in PROBE_COLUMNS[2:]]
        for probe in probes
    ]


def keys_in_order(results: Sequence[Mapping], field: str) -> list[str]:
    """Every key of the results' `field` mappings, in first-seen order."""
    keys: dict[str, None] = {}
    for result in results:
        keys.update(dict.fromkeys(result.get(field) or {}))
    return list(keys)


def trials_text(results: Sequence[Mapping]) -> str:
    """trials.csv's text for these results (in the order given)."""
    initial_keys = keys_in_order(results, "initial_condition")
    physics_keys = keys_in_order(results, "physics")
    outcome_keys = keys_in_order(results, "outcome")
    header = [*TRIAL_LEADING_COLUMNS, *initial_keys, *physics_keys, *outcome_keys,
              *TIMING_COLUMNS]
    rows = [
        [result["experiment"], result["trial"], result["status"],
         result.get("message", "")]
        + [(result.get("initial_condition") or {}).get(key) for key in initial_keys]
        + [(result.get("physics") or {}).get(key) for key in physics_keys]
        + [(result.get("outcome") or {}).get(key) for key in outcome_keys]
        + [result.get(column) for column in TIMING_COLUMNS]
        for result in results
    ]
    return csv_text(header, rows)
