"""The command `python -m drake_wbgrasp.experiments`: the paper's §5 experiments.

`main` parses the command line into a scenario and checks everything before
anything is written (the scenario, the experiments, the Drake model and the
opposition spaces, by building each experiment's diagram once, the output
folder, and the Dask scheduler if one is named); `run` does the same from
Python. Then the trials run, and at the end come the figures, summary.json and
report.md.

Where trials run:
    --workers 1       in this process, with one `drake_wbgrasp.trial.TrialRunner`.
    --workers W       in W spawned worker processes, each building one runner and
                      reusing it; a worker that dies (killed, out of memory,
                      crashed) is replaced and its trial run again once.
    --dask ADDRESS    as tasks on a Dask distributed cluster (see
                      drake_wbgrasp.experiments.dask_runner and docs/scaling.md).
A trial's result depends only on the scenario, the experiment and the trial
index, so every way of running writes the same probes.csv and trials.csv; the
only timing column is trials.csv's wall_s.

What is written to --out, and when:
    .trials/          the run's record: run.json (its scenario and experiments)
                      first, then one JSON file per trial as it finishes,
                      each written atomically (temporary file, fsync, rename).
    scenario.yaml     at the start: the fully resolved scenario.
    probes.csv, trials.csv
                      every finished trial, sorted by experiment, trial and
                      probe, rewritten atomically as trials finish.
    fig*.png, compare.png, summary.json, report.md
                      at the end, from the two CSV files read back.

Faults: a trial that raises, returns NaN, or breaks a physics invariant is
recorded in trials.csv as failed with the reason, and left out of the claims
and figures (their titles count it); the others run on.

Interruptions: Ctrl-C or SIGTERM stops the workers and keeps every finished
trial (so does SIGKILL: the record is on disk). `--resume` finishes the run
without redoing finished trials; its files are the same as an uninterrupted
run's. A folder that holds another run, or this run without --resume, is
refused (exit 2) with a message saying how to resume it, discard it with
--overwrite, or choose another folder; so is a folder that is not empty and
holds no run.

Exit status: 0 every trial succeeded; 1 some trial failed; 2 bad input (one
line `error: <field>: <value>: <allowed>` on stderr, nothing written); 130 or
143 interrupted by SIGINT or SIGTERM (finished trials kept).
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import dataclasses
import io
import json
import math
import multiprocessing
import multiprocessing.connection
import numbers
import os
import shlex
import signal
import sys
import threading
import time
import typing
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from drake_wbgrasp.experiments import analysis

EXPERIMENTS = analysis.EXPERIMENTS
ALL = "all"

# The files this command writes in --out (besides RECORD_DIR); --overwrite
# removes them and leaves any other file alone.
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
# The run's record, inside --out: MANIFEST names the run's scenario and
# experiments, one JSON file per finished trial holds its whole result, LOCK is
# held (flock) while a run writes the folder.
RECORD_DIR = ".trials"
MANIFEST = "run.json"
LOCK = "lock"
RECORD_FORMAT = 1

# trials.csv: these columns first, then the initial-condition keys, then the
# physics keys, then the timing columns. Only TIMING_COLUMNS differ between
# runs of one scenario.
TRIAL_LEADING_COLUMNS = ("experiment", "trial", "status", "message")
TIMING_COLUMNS = ("wall_s",)

# [ours] A trial whose worker process dies is run again on a fresh worker, up
# to this many attempts in all; then it is recorded as failed ("lost") and
# --resume runs it again.
MAX_WORKER_ATTEMPTS = 2
# How long `--dask ADDRESS` waits for the scheduler, s.
DASK_CONNECT_TIMEOUT_S = 10.0

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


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


class Interrupted(KeyboardInterrupt):
    """SIGTERM, raised in the main thread while trials run (SIGINT raises a
    plain KeyboardInterrupt). A KeyboardInterrupt, so that no `except
    Exception` in a trial records it as the trial's failure."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


# --- The simulation, resolved lazily so that tests can replace it. -------------


def _load_scenario(*, filename: str | None, text: str | None):
    """Loads the scenario; bad input raises InputError naming field and value."""
    from drake_wbgrasp.scenario import load_scenario

    try:
        return load_scenario(filename=filename, text=text)
    except Exception as error:  # pydrake's YAML reader raises several kinds.
        raise _scenario_input_error(error, filename=filename, text=text) from None


def _scenario_to_yaml(scenario) -> str:
    from drake_wbgrasp.scenario import scenario_to_yaml

    return scenario_to_yaml(scenario)


# --meshcat / --record DIR: set by main() before run(); they force the trials
# into this process (one viewer), so spawned workers never read them.
_VIEW = {"meshcat": False, "record_dir": None}


def _make_runner(scenario_yaml: str):
    """Builds a TrialRunner (and its Drake diagram) for a scenario given as YAML.

    With --meshcat or --record, a `visualization.VisualizedTrialRunner`: the
    same trials, drawn live in Meshcat and/or recorded to one HTML replay per
    trial.
    """
    from drake_wbgrasp.scenario import load_scenario
    from drake_wbgrasp.trial import TrialRunner

    scenario = load_scenario(text=scenario_yaml)
    if _VIEW["meshcat"] or _VIEW["record_dir"] is not None:
        from drake_wbgrasp.visualization import VisualizedTrialRunner

        return VisualizedTrialRunner(scenario, record_dir=_VIEW["record_dir"])
    return TrialRunner(scenario)


def _check_simulation(scenario, experiments: Sequence[str]):
    """Checks what only the simulation can: the opposition spaces and metric
    regions against the robot's tactile regions, each experiment's schedule,
    and the model (by building each experiment's diagram once).

    Returns:
        The TrialRunner it built, with its diagrams (reused when the trials
        run in this process).

    Raises:
        InputError: naming the field at fault.
    """
    from pydrake.systems.framework import DiagramBuilder

    from drake_wbgrasp.diagram import experiment_schedule
    from drake_wbgrasp.opposition import validate_opposition_space
    from drake_wbgrasp.scenario import scenario_to_yaml
    from drake_wbgrasp.scene import TACTILE_REGIONS, add_scene
    from drake_wbgrasp.trial import sample_initial_condition, start_palm_pose

    known = set(TACTILE_REGIONS)
    a_region = "a tactile region, one of " + ", ".join(TACTILE_REGIONS)
    for i, space in enumerate(scenario.opposition_spaces):
        field = f"opposition_spaces[{i}]"
        count = len(space.virtual_fingers)
        if count < 2:
            raise InputError(f"{field}.virtual_fingers",
                             f"{count} virtual finger{'' if count == 1 else 's'} "
                             f"in {space.name!r}",
                             "at least 2 (an opposition space needs two sides)")
        for j, finger in enumerate(space.virtual_fingers):
            for region in finger.regions:
                if region not in known:
                    raise InputError(f"{field}.virtual_fingers[{j}].regions", region,
                                     a_region)
        try:
            validate_opposition_space(space, known)
        except ValueError as error:
            raise InputError(field, None, _one_line(error)) from None
    for region in scenario.metric_regions:
        if region not in known:
            raise InputError("metric_regions", region, a_region)
    for experiment in experiments:
        try:
            experiment_schedule(scenario, experiment)
        except ValueError as error:
            raise _prefixed_input_error(error, "opposition_spaces") from None
    try:
        add_scene(DiagramBuilder(), scenario)
    except Exception as error:  # Drake's parser raises RuntimeError or ValueError.
        detail = _one_line(error)
        prefix = f"model_url: {scenario.model_url!r}: "
        detail = detail[len(prefix):] if detail.startswith(prefix) else detail
        detail = detail[len("error: "):] if detail.startswith("error: ") else detail
        raise InputError("model_url", scenario.model_url,
                         f"a model file that exists and parses ({detail})") from None
    # Built from the YAML, as every worker's runner is: all run the same text.
    runner = _make_runner(scenario_to_yaml(scenario))
    for experiment in experiments:
        try:
            grasp = runner.diagram(experiment)
            # The start pose's geometry (e.g. a vertical cylinder has no top).
            start_palm_pose(runner.scenario, sample_initial_condition(runner.scenario, 0),
                            grasp.hand.palm_pad_points.mean(axis=0))
        except Exception as error:
            raise _prefixed_input_error(error, "scenario") from None
    return runner


def _prefixed_input_error(error: BaseException, default_field: str) -> InputError:
    """An InputError from a message of the form `<field>: <rest>`."""
    message = _one_line(error)
    field, separator, rest = message.partition(": ")
    if separator and field and " " not in field:
        return InputError(field, None, rest)
    return InputError(default_field, None, message)


def _physics_limits(scenario) -> dict[str, str]:
    """Words on the bounds the trial enforces, for the report's physics table."""
    limits = {}
    bound = getattr(scenario, "max_penetration", None)
    if isinstance(bound, numbers.Real):
        limits["max_penetration_m"] = f"a trial fails above {bound:g} (max_penetration)"
    try:
        from drake_wbgrasp.trial import JOINT_LIMIT_TOLERANCE
    except ImportError:
        return limits
    limits["min_joint_limit_margin_rad"] = (
        f"a trial fails below -{JOINT_LIMIT_TOLERANCE:g} (past a limit)")
    return limits


# --- Scenario errors in one line. ------------------------------------------------

_UNKNOWN_KEY = object()


def _scenario_input_error(error: BaseException, *, filename: str | None,
                          text: str | None) -> InputError:
    """Turns a load_scenario error into `<field>: <value>: <allowed>`.

    A key the schema does not know, or a value of the wrong type, is found by
    walking the YAML against the schema (pydrake's messages do not always name
    the field); a value out of range comes from validate_scenario's message,
    which already has that form.
    """
    message = _one_line(error)
    sources = []  # (label in messages, option, YAML text or None if unreadable)
    if filename is not None:
        try:
            file_text = Path(filename).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            file_text = None
        sources.append((filename, "--scenario", file_text))
    if text is not None:
        sources.append(("--scenario-text", "--scenario-text", text))
    rest = message
    # label and option outlive the loop: they name the source at fault.
    for index, (label, option, _) in enumerate(sources):  # noqa: B007
        if message.startswith(f"{label}: "):
            rest = message[len(label) + 2:]
            sources.insert(0, sources.pop(index))  # Walk the source at fault first.
            break
    else:
        label = option = None

    if "YAML does not parse" in rest:
        where = rest.split("YAML does not parse", 1)[1].split(": must be", 1)[0].strip()
        value = filename if option == "--scenario" else _short(text or "")
        return InputError(option or "--scenario-text", value,
                          f"valid YAML (it does not parse{' ' + where if where else ''})")
    if "must be a readable YAML file" in rest:
        return InputError("--scenario", filename,
                          f"a readable YAML file ({rest.split(': must be', 1)[0]})")

    try:
        from drake_wbgrasp.scenario import Scenario
    except ImportError:
        Scenario = None
    for source_label, _, source_text in sources:
        if Scenario is None or source_text is None:
            break
        try:
            import yaml

            tree = yaml.safe_load(source_text)
        except Exception:
            continue
        if tree is None:
            continue
        problem = _schema_problem(Scenario, tree)
        if problem is not None:
            path, value, allowed = problem
            if value is _UNKNOWN_KEY:
                return InputError(source_label, path, allowed)
            if not path:  # The whole document is of the wrong kind.
                return InputError(source_label, _yaml_value(value), allowed)
            return InputError(path, _yaml_value(value), f"{allowed} (in {source_label})")
    if label is not None:
        return InputError(option if option == "--scenario-text" else label, None, rest)
    # validate_scenario's messages: "<field>: <value>: <allowed>".
    return _prefixed_input_error(error, "scenario")


def _schema_fields(schema) -> dict[str, object] | None:
    """{field name: type} of a dataclass or pydrake-bound struct; else None."""
    if not isinstance(schema, type):
        return None
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints.get(f.name, f.type) for f in dataclasses.fields(schema)}
    fields = getattr(schema, "__fields__", None)
    if isinstance(fields, tuple) and fields and all(hasattr(f, "name") for f in fields):
        return {f.name: f.type for f in fields}
    return None


def _describe_type(schema) -> str:
    origin = typing.get_origin(schema)
    if origin in (list, tuple):
        arguments = typing.get_args(schema)
        return f"a list, each {_describe_type(arguments[0])}" if arguments else "a list"
    if schema is bool:
        return "true or false"
    if schema is int:
        return "a whole number"
    if schema is float:
        return "a number"
    if schema is str:
        return "a string"
    fields = _schema_fields(schema)
    if fields is not None:
        return "a mapping with keys " + ", ".join(fields)
    return getattr(schema, "__name__", str(schema))


def _schema_problem(schema, node, path: str = ""):
    """The first key or value of `node` that pydrake cannot load as `schema`.

    Returns:
        (field path, value, what is allowed), the value being _UNKNOWN_KEY for
        a key the schema lacks; or None if every key loads on its own.
    """
    import yaml
    from pydrake.common.yaml import yaml_load_typed

    fields = _schema_fields(schema)
    if fields is None:
        return None
    if not isinstance(node, dict):
        return path, node, _describe_type(schema)
    for key, value in node.items():
        here = f"{path}.{key}" if path else str(key)
        if key not in fields:
            where = f"a key of {path}" if path else "a scenario key"
            return here, _UNKNOWN_KEY, f"not {where}; allowed: {', '.join(fields)}"
        try:
            yaml_load_typed(schema=schema, data=yaml.safe_dump({key: value}),
                            defaults=schema())
            continue
        except Exception:
            pass
        field_type = fields[key]
        if _schema_fields(field_type) is not None:
            return (_schema_problem(field_type, value, here)
                    or (here, value, _describe_type(field_type)))
        arguments = typing.get_args(field_type)
        if (typing.get_origin(field_type) is list and arguments and isinstance(value, list)
                and _schema_fields(arguments[0]) is not None):
            for index, element in enumerate(value):
                problem = _schema_problem(arguments[0], element, f"{here}[{index}]")
                if problem is not None:
                    return problem
        return here, value, _describe_type(field_type)
    return None


def _yaml_value(value) -> str:
    import yaml

    text = yaml.safe_dump(value, default_flow_style=True, width=10**6).strip()
    text = text[:-3].strip() if text.endswith("...") else text
    return _short(text)


def _short(text: str, limit: int = 60) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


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
        "--scenario-text, then the other options. Exit status: 0 all trials ok, "
        "1 some failed, 2 bad input, 130/143 interrupted (finish with --resume).",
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
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="run the trials as tasks on the Dask scheduler at ADDRESS "
                        "(e.g. tcp://10.0.0.1:8786) instead of local workers; needs "
                        "the dask extra (see docs/scaling.md)")
    parser.add_argument("--out", metavar="DIR", default="results",
                        help="output folder (default results/)")
    parser.add_argument("--resume", action="store_true",
                        help="finish the run in --out: keep its finished trials and run "
                        "the others (same scenario and experiments); a new or empty "
                        "folder starts a run")
    parser.add_argument("--overwrite", action="store_true",
                        help="discard the run in --out (the files this command writes) "
                        "and start again")
    parser.add_argument("--meshcat", action="store_true",
                        help="show the trials live in Meshcat (runs them in this process)")
    parser.add_argument("--record", metavar="DIR",
                        help="write a self-contained HTML replay of each trial into DIR "
                        "(runs them in this process)")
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
    except InputError:
        raise
    except Exception as error:
        if args.scenario is not None and args.scenario_text is not None:
            field = "--scenario/--scenario-text"
        elif args.scenario_text is not None:
            field = "--scenario-text"
        else:
            field = "--scenario"
        raise InputError(field, None, _one_line(error)) from None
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
    """Parses the command line, checks it, and runs the experiments.

    Args:
        argv: the arguments after the program name (default sys.argv[1:]).

    Returns:
        The exit status: 0 all trials succeeded, 1 some failed, 2 bad input,
        130 or 143 interrupted by SIGINT or SIGTERM.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    _VIEW.update(meshcat=False, record_dir=None)
    try:
        args = _parser().parse_intermixed_args(argv)
        experiments = select_experiments(args.experiment)
        if args.dask is not None and args.workers is not None:
            raise InputError("--workers", args.workers,
                             "not used with --dask (the cluster's workers run the "
                             "trials; size it where you start them)")
        workers = (_parse_whole("--workers", args.workers, minimum=1)
                   if args.workers is not None else (os.cpu_count() or 1))
        if args.meshcat or args.record is not None:
            if args.dask is not None:
                raise InputError("--dask", args.dask,
                                 "not used with --meshcat or --record (one local viewer)")
            if args.record is not None and Path(args.record).exists() \
                    and not Path(args.record).is_dir():
                raise InputError("--record", args.record, "a folder (this is a file)")
            workers = 1
            _VIEW["meshcat"] = bool(args.meshcat)
            _VIEW["record_dir"] = None if args.record is None else Path(args.record)
        if args.dask is not None and not args.dask.strip():
            raise InputError("--dask", "", "a scheduler address such as tcp://host:8786")
        out_dir = check_out_dir(args.out)
        if args.resume and args.overwrite:
            raise InputError("--overwrite", "given with --resume",
                             "one or the other (--resume keeps the finished trials, "
                             "--overwrite discards them)")
        scenario = _scenario_from_args(args)
        resume_argv = [arg for arg in argv if arg not in ("--resume", "--overwrite")]
        command = shlex.join(["python", "-m", "drake_wbgrasp.experiments", *resume_argv,
                              "--resume"])
        # run checks everything before it writes anything: an InputError from
        # it is bad input with nothing written.
        return run(scenario=scenario, experiments=experiments, out_dir=out_dir,
                   workers=workers, progress=True, resume=args.resume,
                   overwrite=args.overwrite, dask=args.dask, resume_command=command)
    except _ParserExit as parser_exit:
        return parser_exit.status
    except InputError as error:
        print(error.line(), file=sys.stderr)
        return EXIT_BAD_INPUT


def run(*, scenario, experiments: Sequence[str], out_dir: str | os.PathLike,
        workers: int = 1, progress: bool = False, resume: bool = False,
        overwrite: bool = False, dask=None, resume_command: str | None = None) -> int:
    """Runs the experiments' trials and writes every output (see the module).

    Args:
        scenario: a drake_wbgrasp.scenario.Scenario (trials, probes and the
            switch probe from scenario.experiment).
        experiments: experiment names, or "all".
        out_dir: the output folder, created if needed.
        workers: worker processes; 1 runs the trials in this process.
        progress: show a progress line on stderr (only if stderr is a tty).
        resume: keep the finished trials of the run in out_dir and run the
            others.
        overwrite: discard the run in out_dir first.
        dask: a Dask scheduler address, or a dask.distributed.Client, to run
            the trials on instead of local workers (a Client is not closed).
        resume_command: the command to show, if interrupted, for finishing the
            run.

    Returns:
        0 if every trial succeeded, 1 if any failed, 128 + the signal number if
        interrupted.

    Raises:
        InputError: on a bad scenario, experiment name or output folder,
            before anything is written.
    """
    plan = _prepare(scenario=scenario, experiments=experiments, out_dir=out_dir,
                    workers=workers, resume=resume, overwrite=overwrite, dask=dask)
    return _execute(plan, progress=progress, resume_hint=resume_command)


# --- Checking before writing. -----------------------------------------------------


@dataclasses.dataclass
class _Plan:
    """A checked run, ready to execute."""

    scenario: object
    scenario_yaml: str
    experiments: list[str]
    jobs: list[tuple[str, int]]
    out_dir: Path
    workers: int
    overwrite: bool
    finished: dict  # (experiment, trial) -> result, from the record (--resume)
    runner: object  # the checked TrialRunner when trials run in this process
    client: object  # a dask.distributed.Client, or None
    close_client: bool
    lock: int | None  # the record's lock, held


def _prepare(*, scenario, experiments, out_dir, workers, resume, overwrite, dask) -> _Plan:
    """Every check, in order; nothing is written. Raises InputError."""
    validate_scenario(scenario)
    selected = select_experiments(experiments)
    out_dir = check_out_dir(out_dir)
    if dask is None and (not _is_whole(workers) or workers < 1):
        raise InputError("workers", workers, "a whole number >= 1")
    if resume and overwrite:
        raise InputError("overwrite", "given with resume", "one or the other")
    scenario_yaml = _scenario_to_yaml(scenario)
    runner = _check_simulation(scenario, selected)
    in_process = dask is None and min(workers, len(selected) * scenario.experiment.trials) <= 1
    if not in_process:
        runner = None  # Each worker builds its own; do not keep this one alive.
    # Trial indices count from 0; a trial's randomness depends on (seed, trial)
    # alone, so trial t of every experiment starts from the same condition.
    jobs = [(experiment, trial) for experiment in selected
            for trial in range(scenario.experiment.trials)]
    finished, lock = _check_previous_run(out_dir, scenario_yaml, selected, jobs,
                                         resume=resume, overwrite=overwrite)
    client, close_client = None, False
    try:
        if isinstance(dask, str):
            client, close_client = _connect_dask(dask), True
        elif dask is not None:
            client = dask
    except BaseException:
        _unlock(lock)
        raise
    return _Plan(scenario=scenario, scenario_yaml=scenario_yaml, experiments=selected,
                 jobs=jobs, out_dir=out_dir, workers=workers, overwrite=overwrite,
                 finished=finished, runner=runner, client=client,
                 close_client=close_client, lock=lock)


def _connect_dask(address: str):
    try:
        from drake_wbgrasp.experiments import dask_runner

        return dask_runner.connect(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except ImportError as error:
        raise InputError("--dask", address,
                         "needs dask.distributed: pip install 'drake_wbgrasp[dask]' "
                         f"({_one_line(error)})") from None
    except Exception as error:  # Refused, timed out, bad address: all bad input.
        raise InputError("--dask", address,
                         f"the address of a running Dask scheduler, e.g. "
                         f"tcp://host:8786 ({type(error).__name__}: "
                         f"{_short(_one_line(error), 120)})") from None


def _is_temporary(name: str) -> bool:
    return name.startswith(".") and ".tmp-" in name


def _read_manifest(record: Path) -> dict | None:
    try:
        manifest = json.loads((record / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def _read_record(record: Path, jobs: Sequence[tuple[str, int]]) -> dict:
    """The finished trials in the record: (experiment, trial) -> result.

    Lost trials (their worker died) are not finished: they run again.
    """
    wanted = set(jobs)
    finished = {}
    for path in sorted(record.glob("*.json")):
        if path.name == MANIFEST:
            continue
        try:
            result = json.loads(path.read_text(encoding="utf-8"))
            key = (result["experiment"], int(result["trial"]))
        except (OSError, ValueError, KeyError, TypeError):
            continue  # Not one of ours: ignored (atomic writes leave no halves).
        if key in wanted and not result.get("lost"):
            finished[key] = result
    return finished


def _lock(path: Path, out_dir: Path) -> int:
    """Takes the record's lock (released when this process ends, however)."""
    import fcntl

    descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(descriptor)
        raise InputError("--out", str(out_dir),
                         "a folder no other run is writing (another process holds "
                         f"{path}: wait for it or stop it)") from None
    return descriptor


def _unlock(descriptor: int | None) -> None:
    if descriptor is not None:
        os.close(descriptor)


def _check_previous_run(out_dir: Path, scenario_yaml: str, experiments: list[str],
                        jobs: list[tuple[str, int]], *, resume: bool,
                        overwrite: bool) -> tuple[dict, int | None]:
    """Decides what to do with what --out holds.

    Returns:
        (finished trials to keep, the record's lock if it was taken).

    Raises:
        InputError: the folder holds another run, this run without --resume,
            or other files, and neither --resume nor --overwrite applies; or
            another process is writing it.
    """
    if not out_dir.exists():
        return {}, None
    if not any(not _is_temporary(path.name) for path in out_dir.iterdir()):
        return {}, None
    record = out_dir / RECORD_DIR
    lock = _lock(record / LOCK, out_dir) if (record / LOCK).is_file() else None
    try:
        manifest = _read_manifest(record)
        if overwrite:
            return {}, lock
        if manifest is None:
            raise InputError(
                "--out", str(out_dir),
                "a new or empty folder (this one is not empty and holds no run of this "
                "command to resume): choose another folder with --out, or pass "
                "--overwrite to write here (replacing only the files this command "
                "writes)")
        theirs = list(manifest.get("experiments") or [])
        if manifest.get("scenario_yaml") != scenario_yaml or theirs != list(experiments):
            command = shlex.join(["python", "-m", "drake_wbgrasp.experiments", *theirs,
                                  "--scenario", str(out_dir / "scenario.yaml"),
                                  "--out", str(out_dir), "--resume"])
            raise InputError(
                "--out", str(out_dir),
                f"holds a run of another scenario or other experiments "
                f"({', '.join(theirs) or 'none'}; its scenario is "
                f"{out_dir / 'scenario.yaml'}): resume that run with `{command}`, "
                f"choose another folder with --out, or discard it with --overwrite")
        finished = _read_record(record, jobs)
        if not resume:
            state = "a finished" if len(finished) == len(jobs) else "an unfinished"
            raise InputError(
                "--out", str(out_dir),
                f"holds {state} run of this scenario ({len(finished)} of {len(jobs)} "
                f"trials done): finish it with --resume (finished trials are kept), "
                f"discard it with --overwrite, or choose another folder with --out")
        return finished, lock
    except BaseException:
        _unlock(lock)
        raise


# --- Running trials. -----------------------------------------------------------------


def _failed_result(experiment: str, trial: int, message: str, wall_s: float) -> dict:
    return {"experiment": experiment, "trial": trial, "status": "failed",
            "message": message, "wall_s": wall_s, "initial_condition": {},
            "physics": {}, "probes": []}


def _lost_result(experiment: str, trial: int, message: str) -> dict:
    """A trial lost with its worker: failed now, run again by --resume."""
    result = _failed_result(experiment, trial, f"{message}; --resume runs it again", 0.0)
    result["lost"] = True
    return result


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


def _json_default(value):
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    raise TypeError(f"{type(value).__name__} is not a plain value")


def _plain_result(result) -> dict:
    """The result as the record holds it (a JSON round trip), so that a trial
    run now and one read back by --resume write the same cells."""
    result = _result_to_dict(result)
    try:
        return json.loads(json.dumps(result, default=_json_default))
    except (TypeError, ValueError) as error:
        return _failed_result(result["experiment"], result["trial"],
                              f"result could not be recorded: {error}",
                              result.get("wall_s") or 0.0)


def _result_problem(result: Mapping, probes: int) -> str:
    """Why an "ok" result is not one (NaN, missing probes), or ""."""
    numbers_seen = sorted(int(probe.get("probe", 0)) for probe in result.get("probes") or [])
    if numbers_seen != list(range(1, probes + 1)):
        return (f"returned {len(numbers_seen)} probe rows numbered "
                f"{_short(str(numbers_seen), 40)}, expected 1..{probes}")
    for probe in sorted(result["probes"], key=lambda row: int(row["probe"])):
        for key, value in probe.items():
            if isinstance(value, float) and not math.isfinite(value):
                return f"{value} in {key} at probe {probe['probe']}"
    for key, value in (result.get("physics") or {}).items():
        if isinstance(value, float) and not math.isfinite(value):
            return f"{value} in physics check {key}"
    return ""


def _build_runner(scenario_yaml: str):
    """Returns (runner, None), or (None, why) if building the runner failed."""
    try:
        return _make_runner(scenario_yaml), None
    except Exception as error:  # Reported as every trial's failure.
        return None, f"building the trial runner failed: {type(error).__name__}: {error}"


def _iter_results_in_process(jobs: Sequence[tuple[str, int]], scenario_yaml: str,
                             runner=None) -> Iterator[dict]:
    runner_error = None
    if runner is None:
        runner, runner_error = _build_runner(scenario_yaml)
    for experiment, trial in jobs:
        yield _run_one(runner, runner_error, experiment, trial)


def _worker_main(connection, scenario_yaml: str) -> None:
    """A worker process: builds its runner once, then runs the jobs it is sent
    (None: stop) and sends back each result. It ends when the parent does."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # The parent handles Ctrl-C.
    runner, runner_error = _build_runner(scenario_yaml)
    while True:
        try:
            job = connection.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        result = _run_one(runner, runner_error, *job)
        try:
            connection.send(result)
        except (OSError, ValueError):
            return


@dataclasses.dataclass
class _Worker:
    process: object
    connection: object
    job: tuple[str, int] | None = None


def _iter_results_in_pool(jobs: Sequence[tuple[str, int]], scenario_yaml: str,
                          workers: int) -> Iterator[dict]:
    """Runs the jobs on `workers` worker processes, one job at a time each,
    yielding each result as it finishes. A worker that dies is replaced, and
    its job run again, up to MAX_WORKER_ATTEMPTS in all."""
    # "spawn": each worker starts clean (Drake objects cannot be forked safely
    # or pickled), builds its own runner once, and gets the scenario as YAML.
    context = multiprocessing.get_context("spawn")
    pending = collections.deque(jobs)
    attempts: collections.Counter = collections.Counter()
    pool: list[_Worker] = []

    def start() -> _Worker:
        parent_end, child_end = context.Pipe()
        process = context.Process(target=_worker_main, args=(child_end, scenario_yaml),
                                  name="drake_wbgrasp-worker", daemon=True)
        process.start()
        child_end.close()
        return _Worker(process, parent_end)

    def assign(worker: _Worker) -> None:
        worker.job = pending.popleft() if pending else None
        with contextlib.suppress(OSError):  # It died: its sentinel says so next.
            worker.connection.send(worker.job)

    try:
        for _ in range(min(workers, len(pending))):
            pool.append(start())
        for worker in pool:
            assign(worker)
        while any(worker.job is not None for worker in pool):
            busy = [worker for worker in pool if worker.job is not None]
            ready = set(multiprocessing.connection.wait(
                [worker.connection for worker in busy]
                + [worker.process.sentinel for worker in busy]))
            for worker in busy:
                if worker.connection not in ready and worker.process.sentinel not in ready:
                    continue
                result = None
                try:
                    if worker.connection.poll():
                        result = worker.connection.recv()
                except (EOFError, OSError, ValueError, TypeError, AttributeError,
                        ImportError, IndexError):  # A half-sent or unreadable result.
                    result = None
                if result is not None:
                    worker.job = None
                    yield result
                    assign(worker)
                    continue
                if worker.process.is_alive() and worker.process.sentinel not in ready:
                    continue
                worker.process.join(1.0)
                job, code = worker.job, worker.process.exitcode
                worker.job = None
                worker.connection.close()
                pool.remove(worker)
                attempts[job] += 1
                again = attempts[job] < MAX_WORKER_ATTEMPTS
                print(f"warning: a worker process died (exit code {code}) running "
                      f"{job[0]} trial {job[1]}; "
                      + ("running it again" if again else "recording it as lost"),
                      file=sys.stderr)
                if again:
                    pending.appendleft(job)
                else:
                    yield _lost_result(*job, f"its worker process died (exit code {code}) "
                                             f"on each of {attempts[job]} attempts")
                if pending:
                    replacement = start()
                    pool.append(replacement)
                    assign(replacement)
    finally:
        for worker in pool:
            if worker.process.is_alive():
                worker.process.terminate()
        for worker in pool:
            worker.process.join(2.0)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(2.0)
            worker.connection.close()


def _iter_results(jobs: Sequence[tuple[str, int]], plan: _Plan) -> Iterator[dict]:
    """Runs the jobs where the plan says, yielding results as they finish."""
    if not jobs:
        return (result for result in ())
    if plan.client is not None:
        from drake_wbgrasp.experiments import dask_runner

        return dask_runner.iter_results(plan.client, jobs, plan.scenario_yaml)
    workers = min(plan.workers, len(jobs))
    if workers <= 1:
        return _iter_results_in_process(jobs, plan.scenario_yaml, plan.runner)
    return _iter_results_in_pool(jobs, plan.scenario_yaml, workers)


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


def _job_sort_key(key: tuple[str, int]) -> tuple[int, int]:
    return EXPERIMENTS.index(key[0]), int(key[1])


def _sort_key(result: Mapping) -> tuple[int, int]:
    return _job_sort_key((result["experiment"], result["trial"]))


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


def _record_name(key: tuple[str, int]) -> str:
    return f"{key[0]}-{int(key[1]):05d}.json"


class _ResultWriter:
    """Records each finished trial and keeps probes.csv and trials.csv current.

    A result goes first to its own file in the record (written atomically and
    fsynced: what --resume reads), then both CSV files are rewritten, sorted,
    through a temporary file and a rename, so that a reader or a kill never
    meets half a row. A rewrite costing more than _ALWAYS_REWRITE_S (a very
    large run) is repeated at most once per ten times its cost; `flush`
    rewrites at once.
    """

    _ALWAYS_REWRITE_S = 0.05

    def __init__(self, out_dir: Path, finished: Mapping, *, probes: int):
        self._out_dir = out_dir
        self._record = out_dir / RECORD_DIR
        self._probes = probes
        self._results: dict[tuple[str, int], dict] = {}
        self._probe_text: dict[tuple[str, int], str] = {}
        for result in finished.values():
            self._keep(result)
        self._cost, self._last = 0.0, -math.inf
        self.flush()

    def _keep(self, result: dict) -> None:
        key = (result["experiment"], int(result["trial"]))
        self._results[key] = result
        self._probe_text[key] = _csv_rows_text(_probe_rows(result))

    def add(self, result) -> dict:
        """Records one trial's result; returns it as recorded."""
        result = _plain_result(result)
        if result["status"] == "ok":
            problem = _result_problem(result, self._probes)
            if problem:
                result["status"], result["message"] = "failed", problem
        key = (result["experiment"], int(result["trial"]))
        analysis.atomic_write_text(self._record / _record_name(key),
                                   json.dumps(result) + "\n", durable=True)
        self._keep(result)
        if (self._cost < self._ALWAYS_REWRITE_S
                or time.monotonic() - self._last >= 10 * self._cost):
            self.flush()
        return result

    def flush(self) -> None:
        start = time.monotonic()
        keys = sorted(self._results, key=_job_sort_key)
        probes_text = (_csv_text(analysis.PROBE_COLUMNS, [])
                       + "".join(self._probe_text[key] for key in keys))
        analysis.atomic_write_text(self._out_dir / "probes.csv", probes_text)
        analysis.atomic_write_text(self._out_dir / "trials.csv", self._trials_text(keys))
        self._last = time.monotonic()
        self._cost = self._last - start

    def _trials_text(self, keys) -> str:
        results = [self._results[key] for key in keys]
        initial_keys = _keys_in_order(results, "initial_condition")
        physics_keys = _keys_in_order(results, "physics")
        header = [*TRIAL_LEADING_COLUMNS, *initial_keys, *physics_keys, *TIMING_COLUMNS]
        rows = [
            [result["experiment"], result["trial"], result["status"],
             result.get("message", "")]
            + [(result.get("initial_condition") or {}).get(key) for key in initial_keys]
            + [(result.get("physics") or {}).get(key) for key in physics_keys]
            + [result.get(column) for column in TIMING_COLUMNS]
            for result in results
        ]
        return _csv_text(header, rows)

    @property
    def count(self) -> int:
        return len(self._results)

    @property
    def results(self) -> list[dict]:
        return [self._results[key] for key in sorted(self._results, key=_job_sort_key)]

    @property
    def physics_keys(self) -> list[str]:
        return _keys_in_order(self.results, "physics")


class _Progress:
    """One self-overwriting progress line on stderr (only when it is a tty)."""

    def __init__(self, total_trials: int, probes_per_trial: int, enabled: bool,
                 done: int = 0):
        self._total, self._probes_per_trial = total_trials, probes_per_trial
        self._enabled = enabled
        self._done, self._failed, self._probes_done = done, 0, 0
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


@contextlib.contextmanager
def _sigterm_interrupts():
    """While trials run, SIGTERM raises Interrupted in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _remove_outputs(out_dir: Path) -> None:
    for name in OUTPUT_FILES:
        (out_dir / name).unlink(missing_ok=True)
    for path in (out_dir / RECORD_DIR).glob("*.json"):
        path.unlink()


def _remove_temporaries(*folders: Path) -> None:
    """Removes what an atomic write killed midway left (`.<name>.tmp-<pid>`)."""
    for folder in folders:
        for path in folder.iterdir():
            if _is_temporary(path.name) and path.is_file():
                path.unlink(missing_ok=True)


def _execute(plan: _Plan, *, progress: bool, resume_hint: str | None) -> int:
    start = time.monotonic()
    out_dir, record = plan.out_dir, plan.out_dir / RECORD_DIR
    probes = plan.scenario.experiment.probes
    lock = plan.lock
    writer = None
    try:
        with _sigterm_interrupts():
            out_dir.mkdir(parents=True, exist_ok=True)
            record.mkdir(exist_ok=True)
            if lock is None:
                lock = _lock(record / LOCK, out_dir)
            if plan.overwrite:
                _remove_outputs(out_dir)
            _remove_temporaries(out_dir, record)
            # The manifest first: from then on the folder is this run's.
            analysis.atomic_write_text(record / MANIFEST, json.dumps({
                "format": RECORD_FORMAT, "experiments": plan.experiments,
                "scenario_yaml": plan.scenario_yaml}, indent=1) + "\n", durable=True)
            analysis.atomic_write_text(out_dir / "scenario.yaml", plan.scenario_yaml)
            writer = _ResultWriter(out_dir, plan.finished, probes=probes)
            todo = [job for job in plan.jobs if job not in plan.finished]
            if plan.finished:
                print(f"resuming: {len(plan.finished)} of {len(plan.jobs)} trials already "
                      f"done, {len(todo)} to run", file=sys.stderr)
            progress_line = _Progress(len(plan.jobs), probes,
                                      progress and _stderr_is_tty(), len(plan.finished))
            try:
                with contextlib.closing(_iter_results(todo, plan)) as results:
                    for result in results:
                        progress_line.update(writer.add(result))
            finally:
                progress_line.close()
                writer.flush()
        return _analyse(plan, writer, start)
    except KeyboardInterrupt as interrupt:
        signum = getattr(interrupt, "signum", signal.SIGINT)
        done = writer.count if writer is not None else len(plan.finished)
        print(f"interrupted by {signal.Signals(signum).name}: {done} of {len(plan.jobs)} "
              f"trials finished, kept in {out_dir}; finish the run with: "
              f"{resume_hint or 'the same arguments and --resume'}", file=sys.stderr)
        return 128 + int(signum)
    finally:
        _unlock(lock)
        if plan.close_client:
            plan.client.close()


def _analyse(plan: _Plan, writer: _ResultWriter, start: float) -> int:
    """Claims, figures, summary and report from the finished files; the exit
    status."""
    out_dir = plan.out_dir
    probes = plan.scenario.experiment.probes
    switch_probe = plan.scenario.experiment.switch_probe
    # The analysis reads the files back, so it is exactly what they hold.
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    rows = analysis.select_ok(analysis.read_csv(out_dir / "probes.csv"), trial_rows)
    failed = analysis.failed_counts(trial_rows)
    claims = analysis.compute_claims(rows, probes=probes, switch_probe=switch_probe)
    figures = analysis.write_figures(
        rows, out_dir=out_dir, experiments=plan.experiments, probes=probes,
        switch_probe=switch_probe, failed=failed,
        radius_m=plan.scenario.cylinder.radius)
    summary = analysis.build_summary(
        claims=claims, rows=rows, trial_rows=trial_rows,
        physics_keys=writer.physics_keys, experiments=plan.experiments,
        scenario={"seed": plan.scenario.seed, "trials": plan.scenario.experiment.trials,
                  "probes": probes, "switch_probe": switch_probe,
                  "cylinder_radius_m": plan.scenario.cylinder.radius},
        figures=figures, wall_s=time.monotonic() - start,
        physics_limits=_physics_limits(plan.scenario))
    analysis.write_summary(out_dir / "summary.json", summary)
    analysis.write_report(out_dir / "report.md", summary=summary,
                          scenario_yaml=plan.scenario_yaml)

    n_failed = sum(failed.values())
    holds = " ".join(f"{claim['id']}={_holds_word(claim['holds'])}" for claim in claims)
    print(f"{len(plan.jobs)} trials in {time.monotonic() - start:.1f} s; claims: {holds}; "
          f"see {out_dir / 'report.md'}", file=sys.stderr)
    if n_failed:
        first = next(result for result in writer.results if result["status"] != "ok")
        reason = " ".join(str(first.get("message", "")).split())
        n_lost = sum(bool(result.get("lost")) for result in writer.results)
        lost = (f"; {n_lost} lost with their worker, run again by --resume"
                if n_lost else "")
        print(f"error: {n_failed} of {len(plan.jobs)} trials failed (see "
              f"{out_dir / 'trials.csv'}){lost}; first: {first['experiment']} trial "
              f"{first['trial']}: {reason}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _holds_word(holds: bool | None) -> str:
    return {True: "holds", False: "fails", None: "n/a"}[holds]


__all__ = [
    "InputError",
    "Interrupted",
    "check_out_dir",
    "main",
    "run",
    "select_experiments",
    "validate_scenario",
]
