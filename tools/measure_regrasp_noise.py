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
(N^2), and the jump's floor: the mean |d net force| (N) between successive
probes after probe 10, as report.md measures the jump
(`experiments.outcomes.search_summary`), with the share of those pairs whose
set of touching net-force regions changed and the share of the floor they
carry (docs/method.md, "The jump and its floor").
"""

import argparse
import collections
import itertools
from pathlib import Path

import numpy as np

from drake_wbgrasp.experiments.analysis import read_csv, select_ok
from drake_wbgrasp.experiments.outcomes import search_summary
from drake_wbgrasp.scenario.schema import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a results folder of a step size 0 run")
    folder = Path(parser.parse_args().results)
    # The successful trials' probes, as report.md reads them.
    rows = select_ok(read_csv(folder / "probes.csv"), read_csv(folder / "trials.csv"))
    trials = collections.defaultdict(list)
    for row in rows:
        trials[(row["experiment"], int(row["trial"]))].append(row)
    metric_regions = load_scenario(filename=str(folder / "scenario.yaml")).metric_regions
    for experiment in sorted({key[0] for key in trials}):
        d_error = []
        for (name, _), probes in sorted(trials.items()):
            if name != experiment:
                continue
            probes.sort(key=lambda row: int(row["probe"]))
            for a, b in itertools.pairwise(probes):
                if a["complete"] == "1" and b["complete"] == "1":
                    d_error.append(abs(float(b["error"]) - float(a["error"])))
        d_error = np.array(d_error)
        jump = search_summary(rows, experiment, metric_regions)
        print(f"{experiment}: {len(d_error)} pairs; |d error| median "
              f"{np.median(d_error):.4f}, 90th percentile {np.percentile(d_error, 90):.4f}, "
              f"95th {np.percentile(d_error, 95):.4f} N^2; jump floor (mean |d net force| "
              f"after probe 10) {jump['net_force_jump_mean']:.3f} N, touching set changed "
              f"in {jump['contact_set_changed_share']:.3f} of the pairs, carrying "
              f"{jump['jump_share_from_changed_sets']:.3f} of it")


if __name__ == "__main__":
    main()
