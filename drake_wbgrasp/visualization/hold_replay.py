"""A hold test replayed in Meshcat: the hand, the object and the load."""

from __future__ import annotations

import math

import numpy as np

from drake_wbgrasp.trial.hold_test import HoldResult, HoldTester
from drake_wbgrasp.visualization.drawing import add_arrow, set_arrow

#: The load's arrow in `replay`: colour (r, g, b, a), shaft radius m.
LOAD_ARROW_RGBA = (0.9, 0.1, 0.1, 1.0)
LOAD_ARROW_RADIUS = 0.0015


def replay(tester: HoldTester, result: HoldResult, *, force_scale: float = 0.004,
           frames_per_second: float = 32.0, pause_s: float = 0.3) -> float:
    """Records a traced hold test (`run(..., trace=True)`) in the tester's
    Meshcat, its runs one after another with a pause between, the load drawn
    as an arrow from the object's centre (force_scale m per N); returns the
    recording's length, s."""
    meshcat, plant = tester.meshcat, tester.scene.plant
    if meshcat is None:
        raise ValueError("meshcat: the HoldTester was made without one")
    context = tester.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    path = "hold_test/load"
    add_arrow(meshcat, path, LOAD_ARROW_RGBA, LOAD_ARROW_RADIUS)
    meshcat.DeleteRecording()
    meshcat.StartRecording(frames_per_second=frames_per_second)
    clock = 0.0
    for _, samples in result.trace:
        if not samples:
            continue
        begin, last = samples[0][0], -math.inf
        for t, q, force in samples:
            now = clock + t - begin
            if now - last < 1.0 / frames_per_second:
                continue
            last = now
            context.SetTime(now)
            plant.SetPositions(plant_context, q)
            tester.diagram.ForcedPublish(context)
            p_WO = plant.EvalBodyPoseInWorld(plant_context, tester._object).translation()
            set_arrow(meshcat, path, p_WO, force_scale * np.asarray(force), now)
        clock = last + pause_s
    meshcat.StopRecording()
    meshcat.PublishRecording()
    return clock
