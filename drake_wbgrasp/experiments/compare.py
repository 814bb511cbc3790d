"""Two results folders side by side: `python -m drake_wbgrasp.experiments.compare A B`.

The same machine gives the same bytes; another machine may differ in the last
digits. This command says by how much: for probes.csv and trials.csv, rows
matched by (experiment, trial[, probe]), the largest absolute and relative
difference of each numeric column and how many cells of each other column
differ (timing columns, wall_s, are left out); for summary.json, the same per
number (list positions pooled, claims by id; the run's timings left out); and
whether every claim's verdict agrees. A folder may hold probes.csv
gzip-compressed, as probes.csv.gz (the committed docs/results do).

Exit status: 0 every claim's verdict agrees, 1 some verdict differs, 2 bad
input (a folder or file missing or unreadable). Needs no drake.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from drake_wbgrasp.experiments.analysis import read_csv
from drake_wbgrasp.experiments.columns import TIMING_COLUMNS
from drake_wbgrasp.scenario.errors import InputError

#: The files compared, and the columns that identify a row of each CSV file.
TABLE_KEYS = {"probes.csv": ("experiment", "trial", "probe"),
              "trials.csv": ("experiment", "trial")}
SUMMARY = "summary.json"
#: summary.json's timings: they differ from run to run, and are left out.
SUMMARY_TIMINGS = ("wall_s", "trial_wall_s_total")


@dataclasses.dataclass
class Difference:
    """The largest differences in one column (or one number of the summary).

    Attributes:
        name: the column, or the summary's path.
        compared: how many values were compared.
        numeric: whether the values are numbers.
        max_abs: the largest |a - b| (inf where one side is NaN or missing).
        max_abs_at: where it is (a row key or a path).
        max_rel: the largest |a - b| / max(|a|, |b|).
        max_rel_at: where it is.
        differing: how many values differ at all.
    """

    name: str
    compared: int = 0
    numeric: bool = True
    max_abs: float = 0.0
    max_abs_at: str = ""
    max_rel: float = 0.0
    max_rel_at: str = ""
    differing: int = 0

    def add(self, a, b, where: str) -> None:
        """Compares one pair of values."""
        self.compared += 1
        if a == b:
            return
        x, y = _number(a), _number(b)
        if x is None or y is None:
            self.numeric = self.numeric and x is not None and y is not None
            self.differing += 1
            return
        if math.isnan(x) and math.isnan(y):
            return
        self.differing += 1
        absolute = abs(x - y) if not (math.isnan(x) or math.isnan(y)) else math.inf
        scale = max(abs(x), abs(y))
        relative = absolute / scale if scale > 0 and math.isfinite(absolute) else (
            math.inf if absolute else 0.0)
        if absolute > self.max_abs:
            self.max_abs, self.max_abs_at = absolute, where
        if relative > self.max_rel:
            self.max_rel, self.max_rel_at = relative, where


def _number(value) -> float | None:
    """A cell or JSON value as a number: None for text, NaN for an empty cell."""
    if value is None or value == "":
        return math.nan
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _key_text(row: Mapping, key: Sequence[str]) -> str:
    return "/".join(str(row[column]) for column in key)


def compare_tables(rows_a: Sequence[Mapping], rows_b: Sequence[Mapping],
                   key: Sequence[str]) -> tuple[list[Difference], int, int]:
    """Compares two CSV files' rows, matched by `key`.

    Returns:
        (a Difference per column other than the key and timing columns, rows
        only in A, rows only in B).
    """
    by_key_b = {_key_text(row, key): row for row in rows_b}
    keys_a = {_key_text(row, key) for row in rows_a}
    columns = [column for column in dict.fromkeys([*(rows_a[0] if rows_a else {}),
                                                    *(rows_b[0] if rows_b else {})])
               if column not in key and column not in TIMING_COLUMNS]
    differences = {column: Difference(column) for column in columns}
    for row in rows_a:
        where = _key_text(row, key)
        if where not in by_key_b:
            continue
        other = by_key_b[where]
        for column in columns:
            differences[column].add(row.get(column), other.get(column), where)
    return list(differences.values()), len(keys_a - set(by_key_b)), len(set(by_key_b) - keys_a)


def _leaves(value, path: str = "") -> Iterable[tuple[str, str, object]]:
    """(pooled path, exact path, value) of every leaf: list positions pooled
    as [*], the claims keyed by id."""
    if isinstance(value, Mapping):
        for name, item in value.items():
            yield from _leaves(item, f"{path}.{name}" if path else str(name))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            if isinstance(item, Mapping) and "id" in item and path == "claims":
                yield from _leaves(item, f"claims[{item['id']}]")
            else:
                for pooled, exact, leaf in _leaves(item, f"{path}[*]"):
                    yield pooled, exact.replace("[*]", f"[{index}]", 1), leaf
    else:
        yield path, path, value


def compare_summaries(a: Mapping, b: Mapping) -> list[Difference]:
    """A Difference per pooled path of the two summaries (timings left out)."""
    a = {key: value for key, value in a.items() if key not in SUMMARY_TIMINGS}
    b = {key: value for key, value in b.items() if key not in SUMMARY_TIMINGS}
    leaves_b = {exact: value for _, exact, value in _leaves(b)}
    differences: dict[str, Difference] = {}
    seen = set()
    for pooled, exact, value in _leaves(a):
        seen.add(exact)
        entry = differences.setdefault(pooled, Difference(pooled))
        entry.add(value, leaves_b.get(exact, "(missing)"), exact)
    for _, exact, value in _leaves(b):
        if exact not in seen:
            differences.setdefault(exact, Difference(exact)).add("(missing)", value, exact)
    return list(differences.values())


def verdicts(summary: Mapping) -> dict[str, bool | None]:
    """Claim id -> holds."""
    return {claim["id"]: claim.get("holds") for claim in summary.get("claims", [])}


def _load(folder: Path) -> dict:
    if not folder.is_dir():
        raise InputError("folder", str(folder), "a results folder")
    loaded = {}
    try:
        for name in TABLE_KEYS:
            path = folder / name
            compressed = folder / f"{name}.gz"
            loaded[name] = read_csv(compressed if not path.exists() and compressed.exists()
                                    else path)
        loaded[SUMMARY] = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise InputError("folder", str(folder),
                         f"a results folder with probes.csv (or probes.csv.gz), trials.csv "
                         f"and summary.json "
                         f"({type(error).__name__}: {error})") from None
    return loaded


def _number_text(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.3g}"


def _difference_lines(differences: Sequence[Difference]) -> list[str]:
    differing = [entry for entry in differences if entry.differing]
    lines = [f"{len(differences) - len(differing)} of {len(differences)} columns identical"]
    if differing:
        lines += ["", "| column | values differing | largest absolute | at | "
                  "largest relative | at |", "|---|---|---|---|---|---|"]
    for entry in differing:
        if entry.numeric:
            lines.append(f"| {entry.name} | {entry.differing} of {entry.compared} | "
                         f"{_number_text(entry.max_abs)} | {entry.max_abs_at} | "
                         f"{_number_text(entry.max_rel)} | {entry.max_rel_at} |")
        else:
            lines.append(f"| {entry.name} | {entry.differing} of {entry.compared} | "
                         "(text) | | | |")
    return lines


def compare_folders(a: Path, b: Path) -> tuple[str, bool]:
    """The comparison as markdown, and whether every claim's verdict agrees.

    Raises:
        InputError: a folder or one of its files is missing or unreadable.
    """
    first, second = _load(Path(a)), _load(Path(b))
    lines = [f"# {a} vs {b}", ""]
    for name, key in TABLE_KEYS.items():
        differences, only_a, only_b = compare_tables(first[name], second[name], key)
        lines += [f"## {name}", "",
                  f"{len(first[name])} rows vs {len(second[name])}, matched by "
                  f"{', '.join(key)}; only in A: {only_a}, only in B: {only_b} "
                  f"(not compared: {', '.join(TIMING_COLUMNS)})", "",
                  *_difference_lines(differences), ""]
    lines += [f"## {SUMMARY}", "", f"(not compared: {', '.join(SUMMARY_TIMINGS)})", "",
              *_difference_lines(compare_summaries(first[SUMMARY], second[SUMMARY])), ""]
    holds_a, holds_b = verdicts(first[SUMMARY]), verdicts(second[SUMMARY])
    lines += ["## Claims", "", "| claim | A | B | agree |", "|---|---|---|---|"]
    agree = True
    for claim_id in dict.fromkeys([*holds_a, *holds_b]):
        same = claim_id in holds_a and claim_id in holds_b and (
            holds_a[claim_id] == holds_b[claim_id])
        agree = agree and same
        lines.append(f"| {claim_id} | {holds_a.get(claim_id, '(missing)')} | "
                     f"{holds_b.get(claim_id, '(missing)')} | {'yes' if same else 'NO'} |")
    lines += ["", f"Every claim's verdict agrees: {'yes' if agree else 'no'}"]
    return "\n".join(lines) + "\n", agree


def main(argv: Sequence[str] | None = None) -> int:
    """Compares two results folders; 0 if every verdict agrees, 1 if not, 2 bad input."""
    parser = argparse.ArgumentParser(
        prog="python -m drake_wbgrasp.experiments.compare",
        description="Compares two results folders of python -m drake_wbgrasp.experiments: "
        "the largest differences per column and whether every claim's verdict agrees.")
    parser.add_argument("a", metavar="A", help="a results folder")
    parser.add_argument("b", metavar="B", help="another results folder")
    args = parser.parse_args(argv)
    try:
        text, agree = compare_folders(Path(args.a), Path(args.b))
    except InputError as error:
        print(error.line(), file=sys.stderr)
        return 2
    print(text, end="")
    return 0 if agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
