"""A sweep: plan it (every point's scenario checked, nothing written), then run
its points one after another, each into its own results folder with
`experiments.runner.run`, and tabulate them.

Each point is the base scenario's layers (the defaults, a named scenario, a
file, inline text, the shortcuts) with the point's settings as one more YAML
layer over them, so a setting the grid does not give follows the base (the
switch probe stays half the probes when the grid varies the probes).

Where trials run: every point's run gets the same `workers`, or the same
Dask Client (connected once, closed at the end). Local workers are started
by each point's run (a run's executor is its own).

Interruptions: Ctrl-C or SIGTERM stops the point that is running (its
finished trials are kept by its run); `resume=True` keeps the complete
points (see `record`), resumes a half-done one through the runner's own
resume, and runs the others; sweep.csv then equals an uninterrupted sweep's
but for the timing columns.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from drake_wbgrasp.experiments import records
from drake_wbgrasp.experiments import runner as experiments_runner
from drake_wbgrasp.experiments.files import atomic_write_text, remove_temporaries
from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.sweep import grid, record, table
from drake_wbgrasp.sweep.figure import write_figure

EXIT_OK, EXIT_FAILED = experiments_runner.EXIT_OK, experiments_runner.EXIT_FAILED


@dataclasses.dataclass
class PlannedPoint:
    """A point, checked: its scenario and folder, and whether it is done."""

    point: grid.Point
    scenario: object
    folder: Path
    complete: bool


@dataclasses.dataclass
class SweepPlan:
    """A checked sweep, ready to execute."""

    out_dir: Path
    experiments: list[str]
    grid: list[dict]
    points: list[PlannedPoint]
    identity: dict
    base_yaml: str
    max_penetration: float | None
    command: str
    workers: int
    overwrite: bool
    runner_factory: object
    client: object
    close_client: bool
    lock: object


def run_sweep(*, scenario_layers: Sequence, axes: Sequence[grid.Axis],
              experiments: Sequence[str], out_dir: str | os.PathLike, workers: int = 1,
              dask=None, resume: bool = False, overwrite: bool = False,
              progress: bool = False, resume_command: str | None = None,
              runner_factory=None,
              dask_timeout_s: float = experiments_runner.DASK_CONNECT_TIMEOUT_S) -> int:
    """Runs the experiments at every point of the grid (see the module).

    Args:
        scenario_layers: the base scenario's layers (yaml_layers.YamlLayer),
            in the order they apply.
        axes: the grid (grid.parse_axis of each --grid option).
        experiments: experiment names, or "all".
        out_dir: the sweep's folder, created if needed.
        workers: worker processes of each point's run (1: this process).
        dask: a Dask scheduler address or Client, instead of local workers.
        resume: keep the complete points of the sweep in out_dir, run the others.
        overwrite: discard the sweep in out_dir first.
        progress: show a progress bar over the points on stderr.
        resume_command: the command to show, if interrupted, for finishing it.
        runner_factory: see `experiments.runner.run` (default the simulation's).
        dask_timeout_s: how long to wait for the scheduler at a `dask` address, s.

    Returns:
        0 if every trial of every point succeeded, 1 if any failed, 128 + the
        signal number if interrupted.

    Raises:
        InputError: a bad grid, scenario, experiment name or folder, before
            anything is written (or, rarely, a point's run that refuses its
            folder, after the points before it ran).
    """
    from drake_wbgrasp.experiments.simulation import TrialRunners

    plan = prepare_sweep(scenario_layers=scenario_layers, axes=axes,
                         experiments=experiments, out_dir=out_dir, workers=workers,
                         dask=dask, resume=resume, overwrite=overwrite,
                         command=resume_command or "the same arguments and --resume",
                         runner_factory=runner_factory or TrialRunners(),
                         dask_timeout_s=dask_timeout_s)
    return execute_sweep(plan, progress=progress)


# --- Planning. ------------------------------------------------------------------------


def _annotated(error: InputError, point: grid.Point, fields: Sequence[str]) -> InputError:
    """The error of a point's scenario, naming the grid field and the point."""
    name = f"{grid.OPTION} {error.field}" if error.field in fields else error.field
    allowed = error.allowed.removesuffix(f" (in {grid.OPTION})")
    return InputError(name, error.value, f"{allowed} (at grid point {point.index}: "
                      f"{point.label()})")


def _check_values(layers: Sequence, axes: Sequence[grid.Axis]) -> None:
    """Each value alone over the base, so that an error names its field."""
    from drake_wbgrasp.scenario.schema import scenario_from_layers

    for axis in axes:
        for value, text in zip(axis.values, axis.texts):
            try:
                scenario_from_layers([*layers, grid.settings_layer([(axis.field, value)])])
            except InputError as error:
                if error.field == grid.OPTION:  # A key the schema lacks.
                    raise InputError(f"{grid.OPTION} {axis.field}", text,
                                     error.allowed) from None
                name = error.field if error.field.startswith(axis.field) else axis.field
                raise InputError(f"{grid.OPTION} {name}", error.value,
                                 error.allowed.removesuffix(f" (in {grid.OPTION})")) from None


def _point_scenarios(layers: Sequence, axes: Sequence[grid.Axis],
                     points: Sequence[grid.Point], experiments: Sequence[str]):
    """(base scenario, each point's scenario), every one checked."""
    from drake_wbgrasp.scenario.schema import scenario_from_layers, validate_scenario

    base = scenario_from_layers(layers)
    try:
        validate_scenario(base, experiments=experiments)
        base_problem = None
    except InputError as error:
        base_problem = error
    _check_values(layers, axes)
    fields = [axis.field for axis in axes]
    scenarios = []
    for point in points:
        try:
            scenario = validate_scenario(scenario_from_layers([*layers, point.layer()]),
                                         experiments=experiments)
        except InputError as error:
            if base_problem is not None and base_problem.field == error.field \
                    and error.field not in fields:
                raise base_problem from None
            raise _annotated(error, point, fields) from None
        scenarios.append(scenario)
    return base, scenarios


def _planned_points(out_dir: Path, points, scenarios, experiments, *, overwrite: bool):
    from drake_wbgrasp.scenario.schema import scenario_to_yaml

    planned = []
    for point, scenario in zip(points, scenarios):
        folder = out_dir / record.POINTS_DIR / point.folder
        complete = not overwrite and record.point_complete(
            folder, scenario_yaml=scenario_to_yaml(scenario), experiments=experiments,
            trials=scenario.experiment.trials)
        planned.append(PlannedPoint(point=point, scenario=scenario, folder=folder,
                                    complete=complete))
    return planned


def prepare_sweep(*, scenario_layers, axes, experiments, out_dir, workers, dask, resume,
                  overwrite, command, runner_factory,
                  dask_timeout_s: float = experiments_runner.DASK_CONNECT_TIMEOUT_S
                  ) -> SweepPlan:
    """Every check, in order; nothing is written. Raises InputError."""
    from drake_wbgrasp.scenario.schema import scenario_to_yaml

    selected = experiments_runner.select_experiments(experiments)
    out_dir = experiments_runner.check_out_dir(out_dir)
    if dask is None and (isinstance(workers, bool) or not isinstance(workers, int)
                         or workers < 1):
        raise InputError("workers", workers, "a whole number >= 1")
    if resume and overwrite:
        raise InputError("overwrite", "given with resume", "one or the other")
    points = grid.grid_points(axes)
    base, scenarios = _point_scenarios(scenario_layers, axes, points, selected)
    base_yaml = scenario_to_yaml(base)
    description = grid.grid_description(axes)
    identity = record.identity(experiments=selected, grid=description,
                               base_scenario_yaml=base_yaml)
    planned = _planned_points(out_dir, points, scenarios, selected, overwrite=overwrite)
    done = (sum(entry.complete for entry in planned), len(planned))
    lock = record.check_previous_sweep(out_dir, identity, resume=resume,
                                       overwrite=overwrite, points_done=done)
    try:
        for entry in planned:
            if not entry.complete:
                try:
                    runner_factory.check(entry.scenario, selected)
                except InputError as error:
                    raise _annotated(error, entry.point, [a.field for a in axes]) from None
        client, close_client = experiments_runner.dask_client(dask, dask_timeout_s)
    except BaseException:
        records.release(lock)
        raise
    return SweepPlan(out_dir=out_dir, experiments=selected, grid=description,
                     points=planned, identity=identity, base_yaml=base_yaml,
                     max_penetration=getattr(base, "max_penetration", None),
                     command=command, workers=workers, overwrite=overwrite,
                     runner_factory=runner_factory, client=client,
                     close_client=close_client, lock=lock)


# --- Executing. -----------------------------------------------------------------------


class _AboveBar(io.TextIOBase):
    """A stream whose lines are written above the progress bars (tqdm.write)."""

    def __init__(self, stream):
        super().__init__()
        self._stream, self._pending = stream, ""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self._pending += text
        *lines, self._pending = self._pending.split("\n")
        for line in lines:
            tqdm.write(line, file=self._stream)
        return len(text)

    def flush(self) -> None:
        if self._pending:
            tqdm.write(self._pending, file=self._stream)
            self._pending = ""


def _start_writing(plan: SweepPlan) -> None:
    """Makes the folder this sweep's: lock, manifest, scenario.yaml."""
    out_dir = plan.out_dir
    (out_dir / record.SWEEP_DIR).mkdir(parents=True, exist_ok=True)
    if plan.lock is None:
        plan.lock = record.take_lock(out_dir)
    if plan.overwrite:
        record.remove_outputs(out_dir)
    remove_temporaries(out_dir, out_dir / record.SWEEP_DIR)
    record.write_manifest(out_dir, plan.identity, plan.command)
    atomic_write_text(out_dir / "scenario.yaml", plan.base_yaml)
    (out_dir / record.POINTS_DIR).mkdir(exist_ok=True)


def _write_tables(plan: SweepPlan, rows: dict) -> None:
    table.write_tables(plan.out_dir, points=[p.point for p in plan.points], rows=rows,
                       grid=plan.grid, experiments=plan.experiments)


def _run_point(plan: SweepPlan, entry: PlannedPoint, progress: bool) -> int:
    """Runs (or resumes) one point's run; its exit status."""
    quiet = contextlib.redirect_stderr(_AboveBar(sys.stderr)) if progress \
        else contextlib.nullcontext()
    with quiet:
        return experiments_runner.run(
            scenario=entry.scenario, experiments=plan.experiments, out_dir=entry.folder,
            workers=plan.workers, progress=False, resume=True, dask=plan.client,
            resume_command=plan.command, runner_factory=plan.runner_factory)


def _run_points(plan: SweepPlan, rows: dict, progress: bool) -> None:
    """Runs the points not complete, rewriting the tables after each."""
    todo = [entry for entry in plan.points if not entry.complete]
    if rows:
        print(f"resuming: {len(rows)} of {len(plan.points)} points already done, "
              f"{len(todo)} to run", file=sys.stderr)
    bar = experiments_runner.progress_bar(len(plan.points), len(rows), progress, unit="point")
    tty = experiments_runner.is_terminal(sys.stderr)
    try:
        for entry in todo:
            bar.set_postfix_str(entry.point.folder, refresh=tty)
            status = _run_point(plan, entry, progress)
            if status > 128:  # The point's run caught the interruption.
                raise experiments_runner.Interrupted(status - 128)
            rows[entry.point.index] = table.point_row(entry.point, entry.folder)
            _write_tables(plan, rows)
            bar.update()
    finally:
        bar.close()


def execute_sweep(plan: SweepPlan, *, progress: bool) -> int:
    """Runs the plan's points, then the tables and the figure; the exit status."""
    start = time.monotonic()
    rows = {entry.point.index: table.point_row(entry.point, entry.folder)
            for entry in plan.points if entry.complete}
    try:
        with experiments_runner.sigterm_interrupts():
            _start_writing(plan)
            _run_points(plan, rows, progress)
            _write_tables(plan, rows)
            write_figure(plan.out_dir / "sweep.png", points=[p.point for p in plan.points],
                         rows=rows, max_penetration_m=plan.max_penetration)
    except KeyboardInterrupt as interrupt:
        signum = getattr(interrupt, "signum", signal.SIGINT)
        if (plan.out_dir / record.SWEEP_DIR / record.MANIFEST).is_file():
            _write_tables(plan, rows)
        print(f"sweep interrupted by {signal.Signals(signum).name}: {len(rows)} of "
              f"{len(plan.points)} points complete, kept in {plan.out_dir}; finish the "
              f"sweep with: {plan.command}", file=sys.stderr)
        return 128 + int(signum)
    finally:
        records.release(plan.lock)
        if plan.close_client:
            plan.client.close()
    failed = sum(row["trials_failed"] for row in rows.values())
    print(f"{len(plan.points)} points in {time.monotonic() - start:.1f} s; "
          f"{failed} trials failed; see {plan.out_dir / 'sweep.csv'} and sweep.png",
          file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_OK
