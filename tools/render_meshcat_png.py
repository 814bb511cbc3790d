"""Renders docs/meshcat.png: the Meshcat scene of a grasp, headless.

Runs one trial with drake_wbgrasp.visualization (arm-hand, tactile regions,
cylinder, sensed contacts with normals, net force and moment), writes the
final scene as Meshcat's static HTML (no recording, so the page shows the
grasp at the last probe), and screenshots it with a headless chromium:

    apt-get install -y chromium
    python tools/render_meshcat_png.py [--out docs/meshcat.png]

With --replay it screenshots instead the HTML replay a user gets from
`--record DIR` (the whole trial recorded, the camera as `look_at_grasp`
sets it), as the page opens: docs/replay.png. With --scenario-name NAME of a
two-armed scenario (`twoarm_box`, `twoarm_drum`) it records the trial as
`python -m drake_wbgrasp.twoarm --record DIR` does (the camera of
`twoarm_camera`) and screenshots that replay:

    python tools/render_meshcat_png.py --replay --scenario-name twoarm_box \
        --trial 0 --probes 40 --out docs/replay_twoarm.png

No test depends on this script or on chromium.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np

REPO = pathlib.Path(__file__).resolve().parent.parent


def write_scene_html(path: pathlib.Path, *, experiment: str, trial: int, probes: int,
                     switch_probe: int, distance: float) -> None:
    """Runs the trial and writes its final Meshcat scene to `path`."""
    from pydrake.geometry import Meshcat

    from drake_wbgrasp import visualization
    from drake_wbgrasp.scenario.schema import load_scenario

    scenario = load_scenario(
        text=f"experiment: {{probes: {probes}, switch_probe: {switch_probe}}}")
    meshcat = Meshcat()
    # A little larger than the live default, for a picture.
    style = visualization.ContactStyle(point_radius=0.0035, shaft_radius=0.0011,
                                       normal_length=0.03)
    runner = visualization.VisualizedTrialRunner(scenario, meshcat, style=style)
    result = runner.run(experiment, trial)
    if result.status != "ok":
        raise SystemExit(f"trial failed: {result.message}")
    last = result.probes[-1]
    print(f"{experiment} trial {trial}: probe {last['probe']}, net force "
          f"{last['net_force']:.2f} N, net moment {last['net_moment']:.3f} N*m, "
          f"contacts {last['contacts']}")
    # The grid and the axes clutter a small picture; a see-through cylinder
    # shows the contacts and normals under the fingers.
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    visualization.set_object_opacity(meshcat, scenario, 0.3)
    # Look at the sensed contacts' centroid, obliquely along the cylinder's
    # axis from the side the fingers wrap to.
    snapshot = visualization.last_probe(runner.diagram(experiment), runner.final_context())
    target = snapshot.positions.mean(axis=0)
    X_WC = visualization.object_pose(scenario)
    axis = np.array(X_WC.rotation().col(2))
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    up /= np.linalg.norm(up)
    direction = 0.7 * axis + 0.6 * np.cross(axis, up) + 0.2 * up
    meshcat.SetCameraPose(target + distance * direction / np.linalg.norm(direction), target)
    visualization.write_static_html(meshcat, path)


def write_replay_html(path: pathlib.Path, *, experiment: str | None, trial: int, probes: int,
                      switch_probe: int) -> None:
    """Records the trial as `--record DIR` does and writes its replay."""
    from pydrake.geometry import Meshcat

    from drake_wbgrasp import visualization
    from drake_wbgrasp.scenario.schema import load_scenario

    scenario = load_scenario(
        text=f"experiment: {{probes: {probes}, switch_probe: {switch_probe}}}")
    runner = visualization.VisualizedTrialRunner(scenario, Meshcat())
    result = runner.run(experiment or "proximal-distal", trial, record_html=path)
    if result.status != "ok":
        raise SystemExit(f"trial failed: {result.message}")


def write_twoarm_replay_html(path: pathlib.Path, *, scenario_name: str,
                             experiment: str | None, trial: int, probes: int) -> None:
    """Records a two-armed scenario's trial as `python -m drake_wbgrasp.twoarm
    --record DIR` does (its first schedule unless `experiment` is given) and
    writes its replay to `path`."""
    from pydrake.geometry import Meshcat

    from drake_wbgrasp import visualization
    from drake_wbgrasp.scenario.schema import (
        named_scenario,
        scenario_from_layers,
        validate_scenario,
    )
    from drake_wbgrasp.scenario.yaml_layers import YamlLayer

    scenario = validate_scenario(scenario_from_layers([
        named_scenario(scenario_name),
        YamlLayer(label="--probes", option="--probes", text=f"experiment: {{probes: {probes}}}")
    ]), experiments=())
    experiment = experiment or scenario.schedules[0].name
    runner = visualization.VisualizedTwoArmTrialRunner(scenario, Meshcat())
    result = runner.run(experiment, trial, record_html=path)
    if result.status != "ok":
        raise SystemExit(f"trial failed: {result.message}")
    last = result.probes[-1]
    print(f"{scenario_name} {experiment} trial {trial}: probe {last['probe']}, net force "
          f"{last['net_force']:.2f} N, net moment {last['net_moment']:.3f} N*m, "
          f"contacts {last['contacts']}")


#: How long one headless chromium screenshot may take, s, and how many
#: times it is tried: on this 2-core machine, shared, chromium's virtual-time
#: screenshot of a replay now and then never ends (seen 5 times in 19 on one
#: day, the same page taking 10-20 s when tried again).
SCREENSHOT_TIMEOUT_S = 60
SCREENSHOT_ATTEMPTS = 3


def screenshot(html: pathlib.Path, png: pathlib.Path, size: str) -> None:
    """Screenshots a local HTML page with headless chromium (tried again,
    in a fresh profile, when an attempt hangs)."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        raise SystemExit("chromium not found: apt-get install -y chromium")
    for attempt in range(1, SCREENSHOT_ATTEMPTS + 1):
        with tempfile.TemporaryDirectory() as profile:
            try:
                subprocess.run([
                    browser, "--headless", "--no-sandbox", "--disable-gpu",
                    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                    "--disable-background-networking", "--disable-component-update",
                    "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
                    "--hide-scrollbars", "--virtual-time-budget=8000",
                    f"--window-size={size}", f"--screenshot={png}", html.resolve().as_uri(),
                ], check=True, timeout=SCREENSHOT_TIMEOUT_S)
                return
            except subprocess.TimeoutExpired:
                print(f"chromium: no screenshot in {SCREENSHOT_TIMEOUT_S} s "
                      f"(attempt {attempt} of {SCREENSHOT_ATTEMPTS})", file=sys.stderr)
    raise SystemExit(f"chromium: no screenshot of {html} in {SCREENSHOT_ATTEMPTS} attempts")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "docs" / "meshcat.png"))
    parser.add_argument("--html", help="also keep the static HTML here")
    parser.add_argument("--experiment",
                        help="default proximal-distal; a two-armed scenario's first schedule")
    parser.add_argument("--scenario-name",
                        help="with --replay: a two-armed named scenario (twoarm_box, "
                        "twoarm_drum), recorded as `python -m drake_wbgrasp.twoarm --record`")
    parser.add_argument("--trial", type=int, default=5)
    parser.add_argument("--probes", type=int, default=24)
    parser.add_argument("--switch-probe", type=int, default=12)
    parser.add_argument("--distance", type=float, default=0.3,
                        help="camera distance from the contacts, m")
    parser.add_argument("--window-size", default="1200,900")
    parser.add_argument("--replay", action="store_true",
                        help="screenshot the trial's HTML replay as it opens instead")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(REPO))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        html = pathlib.Path(args.html) if args.html else pathlib.Path(folder) / "scene.html"
        if args.scenario_name is not None:
            if not args.replay:
                parser.error("--scenario-name is for --replay")
            write_twoarm_replay_html(html, scenario_name=args.scenario_name,
                                     experiment=args.experiment, trial=args.trial,
                                     probes=args.probes)
        elif args.replay:
            write_replay_html(html, experiment=args.experiment, trial=args.trial,
                              probes=args.probes, switch_probe=args.switch_probe)
        else:
            write_scene_html(html, experiment=args.experiment or "proximal-distal",
                             trial=args.trial,
                             probes=args.probes, switch_probe=args.switch_probe,
                             distance=args.distance)
        screenshot(html, out, args.window_size)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
