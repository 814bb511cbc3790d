"""What a run is asked to do: the typed scenario and how it is loaded.

The schema (`schema`: the Scenario and its sub-configs, loaded in layers by
`yaml_layers` with `tagged_yaml`'s typed unions), the object shapes
(`objects`), the controller's parameters (`controller_config`), the names of
the experiments (`names`), the named scenarios (`scenarios.yaml`) and bad
input's one-line errors (`errors`). It knows no simulation: every layer above
reads its configuration from here.
"""
