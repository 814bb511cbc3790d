"""Measures each opposition space's re-grasp noise from a run at step size 0.

The line search (drake_wbgrasp/search.py) takes a probe's error as a rise
only when it exceeds the best grasp's by more than the space's re-grasp noise
(`OppositionSpace.regrasp_noise`): the 90th percentile of the error's change
between successive complete probes when the grasp is only probed again,
never moved (docs/method.md, "Steps that converge"). To measure it:

    python -m drake_wbgrasp.experiments palmar thumb-fingers --trials 20 \
        --probes 12 --out /tmp/noise --scenario-text "controller: {step_size: 0.0}"
    python tools/measure_regrasp_noise.py /tmp/noise

It prints, per experiment, the pairs counted and the percentiles of |d error|
(N^2), and the mean |d net force| (N), the floor of the probe-to-probe jump.
"""

import argparse
import collections
import csv
import itertools
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a results folder of a step size 0 run")
    folder = Path(parser.parse_args().results)
    with open(folder / "probes.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    trials = collections.defaultdict(list)
    for row in rows:
        trials[(row["experiment"], int(row["trial"]))].append(row)
    for experiment in sorted({key[0] for key in trials}):
        d_error, d_force = [], []
        for (name, _), probes in sorted(trials.items()):
            if name != experiment:
                continue
            probes.sort(key=lambda row: int(row["probe"]))
            for a, b in itertools.pairwise(probes):
                if a["complete"] == "1" and b["complete"] == "1":
                    d_error.append(abs(float(b["error"]) - float(a["error"])))
                d_force.append(abs(float(b["net_force"]) - float(a["net_force"])))
        d_error = np.array(d_error)
        print(f"{experiment}: {len(d_error)} pairs; |d error| median "
              f"{np.median(d_error):.4f}, 90th percentile {np.percentile(d_error, 90):.4f}, "
              f"95th {np.percentile(d_error, 95):.4f} N^2; mean |d net force| "
              f"{np.mean(d_force):.3f} N")


if __name__ == "__main__":
    main()
