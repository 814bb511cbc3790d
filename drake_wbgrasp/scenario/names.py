"""The names of the paper's experiments, importable without drake.

The single home of these names: the diagram builds their schedules, the
experiments command runs them, and the analysis reads their results.
"""

#: The experiments of paper section 5, in the paper's order (5.1, 5.2, 5.3).
EXPERIMENTS = ("palmar", "thumb-fingers", "proximal-distal")

#: On the command line, every experiment.
ALL = "all"

#: The experiment that switches opposition spaces after the switch probe.
SWITCHING_EXPERIMENT = "proximal-distal"
