# The named scenarios of `python -m drake_wbgrasp.experiments --scenario-name NAME`.
# Each entry is applied over the defaults (drake_wbgrasp/scenario.py), then
# --scenario FILE, --scenario-text and the other options over it. A switch
# probe that no layer gives is half the probes.

# The paper's experiments as published: 40 trials x 40 probes each, the
# proximal-distal switch after probe 20 (the defaults).
paper: {}

# A first run: every experiment, 2 trials x 4 probes each (switch after
# probe 2); well under a minute on 2 cores.
smoke:
  experiment:
    trials: 2
    probes: 4
