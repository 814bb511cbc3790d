"""Two arms and a chest (issue 26; the paper's sections 4.3 and 6): the
command `python -m drake_wbgrasp.twoarm` that runs a two-armed scenario's
experiments (`run`), and their figures and report (`report`); the hold
test of their final grasps at 5 kg (`hold`, `python -m drake_wbgrasp.twoarm.hold`).
docs/twoarm.md tells the experiments, the rules and their sources."""
