"""One closed-loop trial under cProfile: the time inside `Simulator.AdvanceTo`
(C++: the plant, SAP, geometry) against the Python systems' update and calc
functions that AdvanceTo calls back."""

from __future__ import annotations

import cProfile
import io
import pstats
import time
from pathlib import Path

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.trial.runner import TrialRunner


def _function_name(key) -> str:
    filename, line, name = key
    if filename == "~":
        return name
    parts = Path(filename).parts
    short = "/".join(parts[-2:]) if "drake_wbgrasp" in parts else Path(filename).name
    return f"{short}:{line}({name})"


def profile_trial(scenario: Scenario, experiment: str, trial: int, *, top: int = 15) -> dict:
    """One closed-loop trial under cProfile (diagram built beforehand).

    Returns:
        total_s; advance_to_s (AdvanceTo's cumulative time) and
        advance_to_internal_s (its own time: C++ physics, geometry, the
        framework); callbacks (the Python functions AdvanceTo calls back,
        with their cumulative time, largest first); top (the `top` largest
        entries by own time); text (pstats' own listing).
    """
    runner = TrialRunner(scenario)
    runner.diagram(experiment)
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    runner.run(experiment, trial)
    profiler.disable()
    total = time.perf_counter() - start
    stats = pstats.Stats(profiler)
    entries = stats.stats  # key -> (primitive calls, calls, own, cumulative, callers)
    advance = [key for key in entries if "AdvanceTo" in key[2]]
    advance_cum = sum(entries[key][3] for key in advance)
    advance_own = sum(entries[key][2] for key in advance)
    callbacks = {}
    for key, (_, _, _, _, callers) in entries.items():
        for caller in advance:
            if caller in callers:
                edge = callers[caller]  # (primitive calls, calls, own, cumulative)
                name = _function_name(key)
                calls, cumulative = callbacks.get(name, (0, 0.0))
                callbacks[name] = (calls + edge[1], cumulative + edge[3])
    ranked = sorted(entries.items(), key=lambda item: item[1][2], reverse=True)[:top]
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(top)
    return {
        "experiment": experiment, "trial": trial, "total_s": total,
        "advance_to_s": advance_cum, "advance_to_internal_s": advance_own,
        "callbacks": [{"function": name, "calls": calls, "cumulative_s": cumulative}
                      for name, (calls, cumulative)
                      in sorted(callbacks.items(), key=lambda kv: -kv[1][1])],
        "top": [{"function": _function_name(key), "calls": value[1], "own_s": value[2],
                 "cumulative_s": value[3]} for key, value in ranked],
        "text": text.getvalue(),
    }


def format_profile(profile: dict, *, top: int = 10) -> str:
    """A short markdown account of `profile_trial`'s result."""
    total = profile["total_s"]
    python = sum(c["cumulative_s"] for c in profile["callbacks"])

    def share(seconds: float) -> str:
        return f"{seconds:.3g} s ({100 * seconds / total:.0f} %)" if total > 0 else "n/a"

    lines = [f"cProfile of {profile['experiment']} trial {profile['trial']}: "
             f"{total:.3g} s under the profiler",
             f"- Simulator.AdvanceTo, cumulative: {share(profile['advance_to_s'])}",
             f"- AdvanceTo's own time (C++: plant, SAP, geometry, framework): "
             f"{share(profile['advance_to_internal_s'])}",
             f"- Python callbacks from AdvanceTo, cumulative: {share(python)}"]
    lines += [f"  - {c['function']}: {share(c['cumulative_s'])}, {c['calls']} calls"
              for c in profile["callbacks"][:top]]
    lines.append("- largest own times:")
    lines += [f"  - {e['function']}: {share(e['own_s'])}, {e['calls']} calls"
              for e in profile["top"][:top]]
    return "\n".join(lines)
