"""The command `python -m drake_wbgrasp.experiments`: the paper's §5 experiments.

`main` parses the command line into a scenario; `run` runs the trials (one
`drake_wbgrasp.trial.TrialRunner` per worker process, built once and reused),
writes probes.csv and trials.csv as trials finish, and at the end writes them
again sorted, with scenario.yaml, the figures, summary.json and report.md.

Exit status: 0 when every trial succeeded, 1 when some trial failed, 2 on bad
input (one line on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
import multiprocessing
import numbers
import os
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from drake_wbgrasp.experiments import analysis

EXPERIMENTS = analysis.EXPERIMENTS
ALL = "all"

# The files this command writes; stale ones from an earlier run in the same
# folder are removed first, so that the folder describes one run.
OUTPUT_FILES = (
    "probes.csv",
    "trials.csv",
    "scenario.yaml",
    "fig3a.png",
    "fig3b.png",
    "fig4a.png",
    "fig4b.png",
    "compare.png",
    "summary.json",
    "report.md",
)

# trials.csv: these columns first, then the initial-condition keys, then the
# physics keys, then wall_s.
TRIAL_LEADING_COLUMNS = ("experiment", "trial", "status", "message")


class InputError(ValueError):
    """Bad input: reported as one line `error: <field>: <value>: <allowed>`."""

    def __init__(self, field: str, value, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field}: {value}: {allowed}")

    def line(self) -> str:
        if self.value is None:  # The message names the value itself.
            return f"error: {self.field}: {self.allowed}"
        value = "''" if self.value == "" else self.value
        return f"error: {self.field}: {value}: {self.allowed}"


# --- The simulation, resolved lazily so that tests can replace it. -------------


def _load_scenario(*, filename: str | None, text: str | None):
    from drake_wbgrasp.scenario import load_scenario

    return load_scenario(filename=filename, text=text)


def _scenario_to_yaml(scenario) -> str:
    from drake_wbgrasp.scenario import scenario_to_yaml

    return scenario_to_yaml(scenario)


def _make_runner(scenario_yaml: str):
    """Builds a TrialRunner (and its Drake diagram) for a scenario given as YAML."""
    from drake_wbgrasp.scenario import load_scenario
    from drake_wbgrasp.trial import TrialRunner

    return TrialRunner(load_scenario(text=scenario_yaml))


# --- Command line. ----------------------------------------------------------------


class _ParserExit(Exception):
    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are InputError and that never exits."""

    def error(self, message: str):
        if message.startswith("argument "):
            field, _, what = message[len("argument "):].partition(": ")
            raise InputError(field, "(missing)" if "expected" in what else "?", what)
        if message.startswith("unrecognized arguments: "):
            raise InputError("arguments", message.split(": ", 1)[1],
                             "not recognised (see --help)")
        raise InputError("arguments", "?", message)

    def exit(self, status: int = 0, message: str | None = None):
        if message:
            sys.stderr.write(message)
        raise _ParserExit(status)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="python -m drake_wbgrasp.experiments",
        description="Runs the experiments of Platt, Fagg & Grupen (ICRA 2003) §5 "
        "and writes probes.csv, trials.csv, scenario.yaml, figures, summary.json "
        "and report.md. Options override the scenario: --scenario FILE, then "
        "--scenario-text, then the other options.",
    )
    parser.add_argument(
        "experiment", nargs="*", metavar="EXPERIMENT",
        help=f"one or more of {', '.join(EXPERIMENTS)}, {ALL} (default {ALL})",
    )
    parser.add_argument("--trials", metavar="N", help="trials per experiment")
    parser.add_argument("--probes", metavar="N", help="probes per trial")
    parser.add_argument("--switch-probe", metavar="K",
                        help="last palmar probe of proximal-distal (1..probes)")
    parser.add_argument("--seed", metavar="S", help="random seed (>= 0)")
    parser.add_argument("--radius", metavar="METRES", help="cylinder radius, m")
    parser.add_argument("--workers", metavar="W",
                        help="worker processes (default: the number of CPUs)")
    parser.add_argument("--out", metavar="DIR", default="results",
                        help="output folder (default results/)")
    parser.add_argument("--scenario", metavar="FILE", help="scenario YAML file")
    parser.add_argument("--scenario-text", metavar="YAML",
                        help="scenario YAML applied over --scenario")
    return parser


def _parse_whole(field: str, text: str, *, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise InputError(field, text, f"a whole number >= {minimum}") from None
    if value < minimum:
        raise InputError(field, text, f"a whole number >= {minimum}")
    return value


def _parse_positive(field: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(field, text, "a finite number > 0") from None
    if not (math.isfinite(value) and value > 0.0):
        raise InputError(field, text, "a finite number > 0")
    return value


def select_experiments(names: Sequence[str]) -> list[str]:
    """Expands "all", checks names, and orders them as the paper does.

    Args:
        names: experiment names or "all"; empty means all.

    Returns:
        The selected experiments in EXPERIMENTS order, each once.

    Raises:
        InputError: on an unknown name.
    """
    names = list(names) or [ALL]
    selected = set()
    for name in names:
        if name == ALL:
            selected.update(EXPERIMENTS)
        elif name in EXPERIMENTS:
            selected.add(name)
        else:
            raise InputError("EXPERIMENT", name, f"one of {', '.join(EXPERIMENTS)}, {ALL}")
    return [name for name in EXPERIMENTS if name in selected]


def _is_whole(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def validate_scenario(scenario, *, names: Mapping[str, str] | None = None) -> None:
    """Checks the scenario settings this command relies on.

    Args:
        scenario: a drake_wbgrasp.scenario.Scenario.
        names: how to name a field in the error (e.g. "switch_probe" ->
            "--switch-probe" when it came from the command line); default the
            scenario's field path.

    Raises:
        InputError: trials or probes < 1, switch_probe outside 1..probes,
            seed < 0, radius not > 0.
    """
    names = dict(names or {})
    experiment = scenario.experiment
    for field in ("trials", "probes"):
        value = getattr(experiment, field)
        if not _is_whole(value) or value < 1:
            raise InputError(names.get(field, f"experiment.{field}"), value,
                             "a whole number >= 1")
    switch_probe = experiment.switch_probe
    if not _is_whole(switch_probe) or not 1 <= switch_probe <= experiment.probes:
        raise InputError(
            names.get("switch_probe", "experiment.switch_probe"), switch_probe,
            f"a whole number in 1..{experiment.probes} (the number of probes; "
            f"set it with --switch-probe)",
        )
    if not _is_whole(scenario.seed) or scenario.seed < 0:
        raise InputError(names.get("seed", "seed"), scenario.seed, "a whole number >= 0")
    radius = scenario.cylinder.radius
    if not (isinstance(radius, numbers.Real) and math.isfinite(radius) and radius > 0):
        raise InputError(names.get("radius", "cylinder.radius"), radius,
                         "a finite number > 0 (metres)")


def check_out_dir(out_dir: str | os.PathLike) -> Path:
    """Checks that the output folder exists as a folder or can be created.

    Raises:
        InputError: the path is empty, an existing file, under a file, or not
            writable.
    """
    if str(out_dir) == "":
        raise InputError("--out", "", "a folder path")
    path = Path(out_dir)
    if path.exists() and not path.is_dir():
        raise InputError("--out", str(out_dir), "a folder (this is an existing file)")
    ancestor = path.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError("--out", str(out_dir), f"a folder path ({ancestor} is a file)")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError("--out", str(out_dir), f"a writable folder ({ancestor} is not)")
    return path


def _scenario_from_args(args: argparse.Namespace):
    """Loads the scenario (file, then text) and applies the option overrides."""
    if args.scenario is not None and not Path(args.scenario).is_file():
        raise InputError("--scenario", args.scenario, "an existing scenario YAML file")
    overrides = {}  # scenario field -> (option, parsed value)
    if args.trials is not None:
        overrides["trials"] = ("--trials", _parse_whole("--trials", args.trials, minimum=1))
    if args.probes is not None:
        overrides["probes"] = ("--probes", _parse_whole("--probes", args.probes, minimum=1))
    if args.switch_probe is not None:
        overrides["switch_probe"] = (
            "--switch-probe", _parse_whole("--switch-probe", args.switch_probe, minimum=1))
    if args.seed is not None:
        overrides["seed"] = ("--seed", _parse_whole("--seed", args.seed, minimum=0))
    if args.radius is not None:
        overrides["radius"] = ("--radius", _parse_positive("--radius", args.radius))
    try:
        scenario = _load_scenario(filename=args.scenario, text=args.scenario_text)
    except (ValueError, RuntimeError, OSError) as error:
        # load_scenario raises ValueError on bad input; pydrake's YAML reader
        # raises RuntimeError and a file can fail to open: all are bad input.
        if args.scenario is not None and args.scenario_text is not None:
            field = "--scenario/--scenario-text"
        elif args.scenario_text is not None:
            field = "--scenario-text"
        else:
            field = "--scenario"
        message = " ".join(str(error).split()) or type(error).__name__
        raise InputError(field, None, message) from None
    experiment_changes = {
        field: value for field, (_, value) in overrides.items()
        if field in ("trials", "probes", "switch_probe")
    }
    changes = {}
    if experiment_changes:
        changes["experiment"] = dataclasses.replace(scenario.experiment,
                                                    **experiment_changes)
    if "radius" in overrides:
        changes["cylinder"] = dataclasses.replace(scenario.cylinder,
                                                  radius=overrides["radius"][1])
    if "seed" in overrides:
        changes["seed"] = overrides["seed"][1]
    if changes:
        scenario = dataclasses.replace(scenario, **changes)
    validate_scenario(scenario, names={field: option
                                       for field, (option, _) in overrides.items()})
    return scenario


def main(argv: Sequence[str] | None = None) -> int:
    """Parses the command line and runs the experiments.

    Args:
        argv: the arguments after the program name (default sys.argv[1:]).

    Returns:
        The exit status: 0 all trials succeeded, 1 some failed, 2 bad input.
    """
    try:
        args = _parser().parse_args(argv)
        experiments = select_experiments(args.experiment)
        workers = (_parse_whole("--workers", args.workers, minimum=1)
                   if args.workers is not None else (os.cpu_count() or 1))
        out_dir = check_out_dir(args.out)
        scenario = _scenario_from_args(args)
    except _ParserExit as parser_exit:
        return parser_exit.status
    except InputError as error:
        print(error.line(), file=sys.stderr)
        return 2
    return run(scenario=scenario, experiments=experiments, out_dir=out_dir,
               workers=workers, progress=True)


# --- Running trials. -----------------------------------------------------------------


def _failed_result(experiment: str, trial: int, message: str, wall_s: float) -> dict:
    return {"experiment": experiment, "trial": trial, "status": "failed",
            "message": message, "wall_s": wall_s, "initial_condition": {},
            "physics": {}, "probes": []}


def _result_to_dict(result) -> dict:
    if dataclasses.is_dataclass(result) and not isinstance(result, type):
        return dataclasses.asdict(result)
    return dict(result)


def _run_one(runner, runner_error: str | None, experiment: str, trial: int) -> dict:
    """Runs one trial; a trial never raises out of here (failures are results)."""
    start = time.monotonic()
    if runner is None:
        return _failed_result(experiment, trial, runner_error or "no runner", 0.0)
    try:
        result = _result_to_dict(runner.run(experiment, trial))
    except Exception as error:  # The runner promises not to raise; if it does,
        # the trial fails and the others still run.
        return _failed_result(experiment, trial,
                              f"runner raised {type(error).__name__}: {error}",
                              time.monotonic() - start)
    if (result.get("experiment"), result.get("trial")) != (experiment, trial):
        return _failed_result(
            experiment, trial,
            f"runner returned {result.get('experiment')}/{result.get('trial')} "
            f"for {experiment}/{trial}", time.monotonic() - start)
    return result


def _build_runner(scenario_yaml: str):
    """Returns (runner, None), or (None, why) if building the runner failed."""
    try:
        return _make_runner(scenario_yaml), None
    except Exception as error:  # Reported as every trial's failure.
        return None, f"building the trial runner failed: {type(error).__name__}: {error}"


_WORKER_RUNNER = None
_WORKER_ERROR: str | None = None


def _init_worker(scenario_yaml: str) -> None:
    """Pool initializer: builds this process's one TrialRunner."""
    global _WORKER_RUNNER, _WORKER_ERROR
    _WORKER_RUNNER, _WORKER_ERROR = _build_runner(scenario_yaml)


def _run_job(job: tuple[str, int]) -> dict:
    return _run_one(_WORKER_RUNNER, _WORKER_ERROR, *job)


def _iter_results_in_process(jobs: Sequence[tuple[str, int]],
                             scenario_yaml: str) -> Iterator[dict]:
    runner, runner_error = _build_runner(scenario_yaml)
    for experiment, trial in jobs:
        yield _run_one(runner, runner_error, experiment, trial)


def _iter_results_in_pool(jobs: Sequence[tuple[str, int]], scenario_yaml: str,
                          workers: int) -> Iterator[dict]:
    # "spawn": each worker starts clean (Drake objects cannot be forked safely
    # or pickled), builds its own runner once, and gets the scenario as YAML.
    context = multiprocessing.get_context("spawn")
    with context.Pool(processes=workers, initializer=_init_worker,
                      initargs=(scenario_yaml,)) as pool:
        yield from pool.imap_unordered(_run_job, jobs, chunksize=1)


def _iter_results(jobs: Sequence[tuple[str, int]], scenario_yaml: str,
                  workers: int) -> Iterator[dict]:
    """Runs the jobs, yielding each result as it finishes (any order)."""
    workers = min(workers, len(jobs))
    if workers <= 1:
        return _iter_results_in_process(jobs, scenario_yaml)
    return _iter_results_in_pool(jobs, scenario_yaml, workers)


# --- Writing results. ---------------------------------------------------------------


def _cell(value) -> str:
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


def _csv_rows_text(rows: Sequence[Sequence]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(
        [_cell(value) for value in row] for row in rows)
    return buffer.getvalue()


def _csv_text(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    return _csv_rows_text([header, *rows])


def _sort_key(result: Mapping) -> tuple[int, int]:
    return EXPERIMENTS.index(result["experiment"]), int(result["trial"])


def _probe_rows(result: Mapping) -> list[list]:
    probes = sorted(result.get("probes") or [], key=lambda probe: int(probe["probe"]))
    return [
        [result["experiment"], result["trial"]]
        + [probe.get(column) for column in analysis.PROBE_COLUMNS[2:]]
        for probe in probes
    ]


def _keys_in_order(results: Sequence[Mapping], field: str) -> list[str]:
    keys: dict[str, None] = {}
    for result in results:
        keys.update(dict.fromkeys(result.get(field) or {}))
    return list(keys)


class _ResultWriter:
    """Appends each trial's probe rows to probes.csv as it arrives and keeps
    trials.csv current; `finish` rewrites both sorted."""

    def __init__(self, out_dir: Path):
        self._out_dir = out_dir
        self._results: list[dict] = []
        self._probes_stream = open(out_dir / "probes.csv", "w", newline="",
                                   encoding="utf-8")
        self._probes_stream.write(_csv_text(analysis.PROBE_COLUMNS, []))
        self._probes_stream.flush()

    def add(self, result: dict) -> None:
        self._results.append(result)
        rows = _probe_rows(result)
        self._probes_stream.write(_csv_rows_text(rows))
        self._probes_stream.flush()
        # Its columns grow with the keys the trials report, so trials.csv is
        # rewritten (it is small) rather than appended.
        self._write_trials()

    def close(self) -> None:
        self._probes_stream.close()

    @property
    def results(self) -> list[dict]:
        return sorted(self._results, key=_sort_key)

    @property
    def physics_keys(self) -> list[str]:
        return _keys_in_order(self.results, "physics")

    def _write_trials(self) -> None:
        results = self.results
        initial_keys = _keys_in_order(results, "initial_condition")
        physics_keys = _keys_in_order(results, "physics")
        header = [*TRIAL_LEADING_COLUMNS, *initial_keys, *physics_keys, "wall_s"]
        rows = [
            [result["experiment"], result["trial"], result["status"],
             result.get("message", "")]
            + [(result.get("initial_condition") or {}).get(key) for key in initial_keys]
            + [(result.get("physics") or {}).get(key) for key in physics_keys]
            + [result.get("wall_s")]
            for result in results
        ]
        analysis.atomic_write_text(self._out_dir / "trials.csv", _csv_text(header, rows))

    def finish(self) -> None:
        """Rewrites probes.csv and trials.csv sorted by experiment, trial, probe."""
        self.close()
        rows = [row for result in self.results for row in _probe_rows(result)]
        analysis.atomic_write_text(self._out_dir / "probes.csv",
                                   _csv_text(analysis.PROBE_COLUMNS, rows))
        self._write_trials()


class _Progress:
    """One self-overwriting progress line on stderr (only when it is a tty)."""

    def __init__(self, total_trials: int, probes_per_trial: int, enabled: bool):
        self._total, self._probes_per_trial = total_trials, probes_per_trial
        self._enabled = enabled
        self._done = self._failed = self._probes_done = 0
        self._start = time.monotonic()

    def update(self, result: Mapping) -> None:
        self._done += 1
        self._failed += result["status"] != "ok"
        self._probes_done += len(result.get("probes") or [])
        if not self._enabled:
            return
        elapsed = max(time.monotonic() - self._start, 1e-9)
        rate = self._probes_done / elapsed
        remaining = (self._total - self._done) * self._probes_per_trial
        eta = _duration(remaining / rate) if rate > 0 else "?"
        failed = f", {self._failed} failed" if self._failed else ""
        sys.stderr.write(f"\r{self._done}/{self._total} trials{failed}, "
                         f"{rate:.2f} probes/s, ETA {eta}   ")
        sys.stderr.flush()

    def close(self) -> None:
        if self._enabled and self._done:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def run(*, scenario, experiments: Sequence[str], out_dir: str | os.PathLike,
        workers: int, progress: bool) -> int:
    """Runs the experiments' trials and writes every output.

    Args:
        scenario: a drake_wbgrasp.scenario.Scenario (trials, probes and the
            switch probe from scenario.experiment).
        experiments: experiment names, or "all".
        out_dir: the output folder, created if needed.
        workers: worker processes; 1 runs the trials in this process.
        progress: show a progress line on stderr (only if stderr is a tty).

    Returns:
        0 if every trial succeeded, 1 if any failed.

    Raises:
        InputError: on a bad scenario, experiment name or output folder.
    """
    validate_scenario(scenario)
    selected = select_experiments(experiments)
    out_dir = check_out_dir(out_dir)
    if not _is_whole(workers) or workers < 1:
        raise InputError("workers", workers, "a whole number >= 1")
    trials = scenario.experiment.trials
    probes = scenario.experiment.probes
    switch_probe = scenario.experiment.switch_probe
    # Trial indices count from 0; a trial's randomness depends on (seed, trial)
    # alone, so trial t of every experiment starts from the same condition.
    jobs = [(experiment, trial) for experiment in selected for trial in range(trials)]
    scenario_yaml = _scenario_to_yaml(scenario)

    start = time.monotonic()
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in OUTPUT_FILES:
        (out_dir / name).unlink(missing_ok=True)
    analysis.atomic_write_text(out_dir / "scenario.yaml", scenario_yaml)
    writer = _ResultWriter(out_dir)
    progress_line = _Progress(len(jobs), probes, progress and _stderr_is_tty())
    try:
        for result in _iter_results(jobs, scenario_yaml, workers):
            writer.add(result)
            progress_line.update(result)
    finally:
        progress_line.close()
        writer.close()
    writer.finish()

    # The analysis reads the files back, so it is exactly what they hold.
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    rows = analysis.select_ok(analysis.read_csv(out_dir / "probes.csv"), trial_rows)
    failed = analysis.failed_counts(trial_rows)
    claims = analysis.compute_claims(rows, probes=probes, switch_probe=switch_probe)
    figures = analysis.write_figures(
        rows, out_dir=out_dir, experiments=selected, probes=probes,
        switch_probe=switch_probe, failed=failed, radius_m=scenario.cylinder.radius)
    summary = analysis.build_summary(
        claims=claims, rows=rows, trial_rows=trial_rows,
        physics_keys=writer.physics_keys, experiments=selected,
        scenario={"seed": scenario.seed, "trials": trials, "probes": probes,
                  "switch_probe": switch_probe,
                  "cylinder_radius_m": scenario.cylinder.radius},
        figures=figures, wall_s=time.monotonic() - start)
    analysis.write_summary(out_dir / "summary.json", summary)
    analysis.write_report(out_dir / "report.md", summary=summary,
                          scenario_yaml=scenario_yaml)

    n_failed = sum(failed.values())
    holds = " ".join(f"{claim['id']}={_holds_word(claim['holds'])}" for claim in claims)
    print(f"{len(jobs)} trials in {time.monotonic() - start:.1f} s; claims: {holds}; "
          f"see {out_dir / 'report.md'}", file=sys.stderr)
    if n_failed:
        first = next(result for result in writer.results if result["status"] != "ok")
        reason = " ".join(str(first.get("message", "")).split())
        print(f"error: {n_failed} of {len(jobs)} trials failed (see "
              f"{out_dir / 'trials.csv'}); first: {first['experiment']} trial "
              f"{first['trial']}: {reason}", file=sys.stderr)
        return 1
    return 0


def _holds_word(holds: bool | None) -> str:
    return {True: "holds", False: "fails", None: "n/a"}[holds]


__all__ = ["main", "run", "InputError", "select_experiments", "validate_scenario",
           "check_out_dir"]
