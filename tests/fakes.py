"""Fake trial results for the tests that must not simulate, built from the real names.

A fake probe row has exactly the logger's fields (`trial.result.PROBE_ROW_KEYS`, in
order), a fake physics watch exactly the runner's (`PHYSICS_KEYS`); contacts are real
tactile regions (`station.scene.TACTILE_REGIONS`), each probe's space is named as the
scenario names it and scheduled as the grasp diagram schedules it
(`trial.diagram.experiment_schedule`, `controller.sequencer.fixed_stage`). Fake runners
return `TrialResult`s and follow `TrialRunnerProtocol`. tests/test_fakes.py ties these to
the real logger and the real runner.
"""

from __future__ import annotations

import numpy as np

from drake_wbgrasp.controller.sequencer import fixed_stage
from drake_wbgrasp.station.scene import TACTILE_REGIONS
from drake_wbgrasp.trial.diagram import experiment_schedule
from drake_wbgrasp.trial.result import PHYSICS_KEYS, PROBE_ROW_KEYS, TrialResult
from drake_wbgrasp.trial.starts import sample_initial_condition

# A row's values where a fake does not give them, typed as the logger types them
# (`trial.logger.probe_row`); `probe_row` fills in the ones that follow from others.
_ROW_DEFAULTS = {
    "net_force": 0.0, "net_moment": 0.0, "contacts": "", "space_net_force": 0.0,
    "space_net_moment": 0.0, "error": 0.0, "missing": "", "attempts": 0,
    "decision": "step", "step_scale": 1.0, "step_length": 0.01, "executed_length": 0.0,
    "moment_share": 0.0, "sim_time": 0.0, "max_penetration": 0.0, "untracked_contacts": 0,
}


def probe_row(probe: int, opposition_space: str, **values) -> dict:
    """One probe row with every field of PROBE_ROW_KEYS, in order.

    Fields not given take the defaults above (a complete probe that steps); net_force_all
    and net_moment_all follow net_force and net_moment, n_contacts the contacts,
    best_probe and best_error this probe.

    Raises:
        KeyError: a field the real rows do not have, or a contact no tactile region is.
    """
    unknown = set(values) - set(PROBE_ROW_KEYS)
    if unknown:
        raise KeyError(f"not a probe row field: {sorted(unknown)}")
    row = {**_ROW_DEFAULTS, "probe": probe, "opposition_space": opposition_space, **values}
    contacts = [name for name in str(row["contacts"]).split(";") if name]
    unknown_regions = set(contacts) - set(TACTILE_REGIONS)
    if unknown_regions:
        raise KeyError(f"not a tactile region: {sorted(unknown_regions)}")
    row.setdefault("net_force_all", row["net_force"])
    row.setdefault("net_moment_all", row["net_moment"])
    row.setdefault("n_contacts", len(contacts))
    row.setdefault("complete", 1)
    row.setdefault("best_probe", probe)
    row.setdefault("best_error", row["error"])
    return {key: row[key] for key in PROBE_ROW_KEYS}


def physics(**values) -> dict:
    """A physics watch with every field of PHYSICS_KEYS, in order (a sound trial's
    values where not given)."""
    unknown = set(values) - set(PHYSICS_KEYS)
    if unknown:
        raise KeyError(f"not a physics field: {sorted(unknown)}")
    sound = {"max_penetration_m": 0.001, "min_joint_limit_margin_rad": 0.1,
             "untracked_contacts": 0}
    return {key: values.get(key, sound[key]) for key in PHYSICS_KEYS}


def space_of_probe(scenario, experiment: str, probe: int):
    """The opposition space (an `OppositionSpace` of the scenario) that probe `probe`
    (from 1) of `experiment` runs in, as the grasp diagram schedules it."""
    stages, stage_ends = experiment_schedule(scenario, experiment)
    return scenario.opposition_spaces[stages[fixed_stage(probe, stage_ends)]]


def touching(space, rng: np.random.Generator, *, drop: float = 0.2,
             complete: bool = True) -> tuple[str, str]:
    """(contacts, missing) of a fake probe in `space`: its regions in touch and those
    not, as the logger joins them. Each region but the first of its virtual finger is
    left out with probability `drop`, so that each region's touch share varies; an
    incomplete probe (`complete` False) also misses every region of the space's last
    virtual finger."""
    contacts, missing = [], []
    last = len(space.virtual_fingers) - 1
    for index, finger in enumerate(space.virtual_fingers):
        for k, region in enumerate(finger.regions):
            left_out = (not complete and index == last) or (k > 0 and rng.random() < drop)
            (missing if left_out else contacts).append(region)
    return ";".join(contacts), ";".join(missing)


def result(scenario, experiment: str, trial: int, rows: list, *, wall_s: float = 0.01,
           status: str = "ok", message: str = "", **physics_values) -> TrialResult:
    """A TrialResult of these rows: the trial's real start (`starts.sample_initial_condition`,
    no raise) and a physics watch (a sound trial's where not given)."""
    initial = {**sample_initial_condition(scenario, trial), "start_raise_m": 0.0}
    return TrialResult(experiment=experiment, trial=trial, status=status, message=message,
                       wall_s=wall_s, initial_condition=initial,
                       physics=physics(**physics_values), probes=rows)
