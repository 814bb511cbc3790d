"""The tests' fake trial runners are tied to the real ones: the real logger's row has
exactly the column list, every fake's rows and physics have the same fields with the
same types, real region and space names and the real schedule, and the real runner and
every fake follow `TrialRunnerProtocol`."""

from __future__ import annotations

import fakes
import numpy as np
import pytest
import test_experiments_command
import test_experiments_reliability
import test_sweep

from drake_wbgrasp.controller.probe import ProbeSnapshot
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.station.scene import TACTILE_REGIONS
from drake_wbgrasp.trial.logger import probe_row
from drake_wbgrasp.trial.result import (
    PHYSICS_KEYS,
    PROBE_ROW_KEYS,
    TrialResult,
    TrialRunnerProtocol,
)
from drake_wbgrasp.trial.runner import TrialRunner

SCENARIO = "seed: 3\nexperiment: {trials: 2, probes: 5, switch_probe: 2}"


def real_row() -> dict:
    """The real logger's row of a probe that touched three real regions."""
    scenario = load_scenario(text=SCENARIO)
    regions = ("palm_thumb_base", "palm_finger_base", "index_distal")
    normals = np.array([[0.0, 0.0, -1.0], [0.6, 0.0, -0.8], [-1.0, 0.0, 0.0]])
    snapshot = ProbeSnapshot(
        probe=4, time=3.25, space_index=0, regions=regions,
        positions=np.array([[0.0, 0.0, 0.04], [0.02, 0.0, 0.035], [0.04, 0.0, 0.0]]),
        normals=normals, forces=np.array([1.5, 0.7, 0.2]), displacements=np.zeros((3, 3)),
        space_error=0.9, step_length=0.01, best_probe=3, best_error=0.8)
    return probe_row(snapshot, scenario.opposition_spaces[0], 0.0012, 2)


def test_the_real_probe_row_has_exactly_the_column_list():
    """logger.probe_row writes PROBE_ROW_KEYS, in order, and nothing else (probes.csv's
    columns follow them); the untracked contacts it is given reach the row."""
    row = real_row()
    assert tuple(row) == PROBE_ROW_KEYS
    assert row["untracked_contacts"] == 2 and row["n_contacts"] == 3
    assert row["opposition_space"] == "palmar"


def fake_runners():
    """(name, a fake runner of SCENARIO) for every fake trial runner of the tests."""
    scenario = load_scenario(text=SCENARIO, experiments=())
    return [("command", test_experiments_command.FakeTrialRunner(scenario, [], None)),
            ("sweep", test_sweep.FakeRunner(scenario, [], None, ()))]


@pytest.mark.parametrize("name, dut", fake_runners())
def test_every_fakes_rows_are_the_real_rows_fields(name, dut):
    """A fake's results are TrialResults whose rows have the real row's fields in order,
    each of the real row's type, and whose physics has PHYSICS_KEYS; they touch real
    tactile regions, and each probe is in the space the real schedule gives it (palmar,
    thumb_fingers; proximal-distal switching after the switch probe)."""
    assert isinstance(dut, TrialRunnerProtocol)
    types = {key: type(value) for key, value in real_row().items()}
    switch, probes = dut.scenario.experiment.switch_probe, dut.scenario.experiment.probes
    expected = {"palmar": ["palmar"] * probes, "thumb-fingers": ["thumb_fingers"] * probes,
                "proximal-distal": ["palmar"] * switch + ["thumb_fingers"] * (probes - switch)}
    for experiment in EXPERIMENTS:
        result = dut.run(experiment, 0)
        assert isinstance(result, TrialResult)
        assert tuple(result.physics) == PHYSICS_KEYS
        assert [row["opposition_space"] for row in result.probes] == expected[experiment]
        for row in result.probes:
            assert tuple(row) == PROBE_ROW_KEYS
            assert {key: type(value) for key, value in row.items()} == types, name
            touching = row["contacts"].split(";")
            assert touching and set(touching) <= set(TACTILE_REGIONS)
            assert row["n_contacts"] == len(touching)


def test_a_fake_row_refuses_a_field_or_region_the_real_rows_lack():
    """The fakes' row builder names what the real rows do not have."""
    with pytest.raises(KeyError, match="non_tactile_contacts"):
        fakes.probe_row(1, "palmar", non_tactile_contacts=1)
    with pytest.raises(KeyError, match="palm_thenar"):
        fakes.probe_row(1, "palmar", contacts="palm_thenar;palm_finger_base")
    with pytest.raises(KeyError, match="max_contact_force"):
        fakes.physics(max_contact_force=1.0)


def test_the_real_runner_and_the_runners_wrapping_it_follow_the_protocol():
    """The real TrialRunner follows TrialRunnerProtocol, and so do the reliability tests'
    runners that wrap it (no trial runs here)."""
    runner = TrialRunner(load_scenario(text=SCENARIO))
    assert isinstance(runner, TrialRunnerProtocol)
    for wrapper in (test_experiments_reliability._NoTrials,
                    test_experiments_reliability.FaultyRunner,
                    test_experiments_reliability._DyingRunner):
        assert isinstance(wrapper(runner), TrialRunnerProtocol), wrapper.__name__
    assert not isinstance(object(), TrialRunnerProtocol)
