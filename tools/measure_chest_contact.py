"""Where the drum must stand to be held against the chest on physics
(issue 26, docs/twoarm.md "Physics").

The rule: the drum's side that far inside the chest pad at which the chest's
contact force, as the tactile sensor reads it at rest
(`tactile.static_contact_readings`), is the target force (1 N: the force the
kinematic world gives every touching region). Bisects the depth behind the
chest pad's face and prints the chest's force at a few depths, then the
drum's x for the scenario:

    python tools/measure_chest_contact.py [--target-n 1.0]
"""

from __future__ import annotations

import argparse

from drake_wbgrasp.scenario.schema import named_scenario, scenario_from_layers, validate_scenario
from drake_wbgrasp.scenario.yaml_layers import YamlLayer
from drake_wbgrasp.station.hydroelastic import make_hydroelastic_station

#: The kinematic drum's x (0.1 mm in front of the chest pad), m.
KINEMATIC_X = 0.2651
#: Its gap to the pad, m: the pad's face is at KINEMATIC_X - GAP - radius.
GAP = 1e-4


def chest_force(depth: float) -> tuple[float, float]:
    """(the drum's x, the chest's force, N) with the drum `depth` (m) into
    the chest pad."""
    base = named_scenario("twoarm_drum")
    x = round(KINEMATIC_X - GAP - depth, 9)
    layers = [base, YamlLayer(label="measure", option="--scenario-text", text=(
        "world: !Hydroelastic {}\n"
        f"object: !Cylinder {{radius: 0.135, length: 0.30, position: [{x!r}, 0.0, 0.24], "
        "rpy_deg: [0.0, 0.0, 0.0]}"))]
    station = make_hydroelastic_station(validate_scenario(scenario_from_layers(layers),
                                                          experiments=()))
    context = station.diagram.CreateDefaultContext()
    force = station.diagram.GetOutputPort("tactile_force").Eval(context)
    return x, float(force[station.scene.spec.tactile_regions.index("chest")])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target-n", type=float, default=1.0)
    args = parser.parse_args()
    for depth in (0.0, 5e-5, 9e-5, 9.5e-5, 1e-4, 2e-4):
        x, force = chest_force(depth)
        print(f"depth {depth * 1e6:7.2f} um  x {x:.9f}  chest {force:8.3f} N")
    lo, hi = 0.0, 2e-4
    while hi - lo > 1e-10:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if chest_force(mid)[1] > args.target_n else (mid, hi)
    x, force = chest_force(hi)
    print(f"target {args.target_n} N: depth {hi * 1e6:.2f} um, x {x:.9f}, chest {force:.4f} N")


if __name__ == "__main__":
    main()
