"""The sensitivity table: one markdown row per point of several sweeps.

Each argument is a sweep folder (`python -m drake_wbgrasp.sweep ... --out DIR`)
whose grid varies one factor around the defaults. The table shows, per
point, the factor and its value, each claim's number and verdict, the share
of complete probes per experiment, the failed trials and the deepest
penetration:

    python tools/sensitivity_table.py SWEEP_DIR [SWEEP_DIR ...] > table.md
"""

import argparse
import csv
from pathlib import Path

#: (columns of sweep.csv, heading, digits) of each claim's numbers; a claim
#: with two parts shows both (C5, C6: force ratio / moment ratio).
CLAIM_NUMBERS = ((("C1_fraction",), "C1 share < 1.5 N", 2),
                 (("C2_relative_reduction",), "C2 reduction", 2),
                 (("C3_ratio",), "C3 ratio", 2),
                 (("C4_n_stuck",), "C4 stuck", 0),
                 (("C5_force_ratio", "C5_moment_ratio"), "C5 force / moment ratio", 2),
                 (("C6_force_ratio", "C6_moment_ratio"), "C6 force / moment ratio", 2))
FIXED = {"point", "folder", "wall_s", "trial_wall_s", "trials", "trials_failed",
         "max_penetration_m", "min_joint_limit_margin_rad"}


def _number(text: str, digits: int) -> str:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return text or "-"
    return f"{value:.{digits}f}" if digits else f"{value:.0f}"


def _factor(row: dict) -> str:
    fields = [key for key in row if key not in FIXED and not key.startswith(("C", "complete_"))]
    return ", ".join(f"{key.split('.')[-1]}={Path(row[key]).stem if '/' in row[key] else row[key]}"
                     for key in fields)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", help="sweep folders")
    folders = parser.parse_args().sweeps
    heads = ["point", *(head for _, head, _ in CLAIM_NUMBERS), "complete (p / t-f / p-d)",
             "failed", "max pen. (mm)"]
    print("| " + " | ".join(heads) + " |")
    print("|" + "---|" * len(heads))
    for folder in folders:
        with open(Path(folder) / "sweep.csv", newline="") as file:
            for row in csv.DictReader(file):
                claims = [" / ".join(_number(row.get(col, ""), d) for col in cols)
                          + f" {'✓' if row.get(cols[0][:2] + '_verdict') == 'holds' else '✗'}"
                          for cols, _, d in CLAIM_NUMBERS]
                complete = " / ".join(_number(row.get(f"complete_{e}", ""), 3)
                                      for e in ("palmar", "thumb-fingers", "proximal-distal"))
                print(f"| {_factor(row)} | " + " | ".join(claims) + f" | {complete} | "
                      f"{row.get('trials_failed')} of {row.get('trials')} | "
                      f"{_number(str(float(row.get('max_penetration_m') or 'nan') * 1000), 2)} |")


if __name__ == "__main__":
    main()
