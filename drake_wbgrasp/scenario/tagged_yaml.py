"""YAML with type tags (`object: !Box {size: [0.06, 0.06, 0.2]}`), in plain PyYAML.

pydrake's `yaml_load_typed` picks one type of a typed union (`Cylinder | Box
| ...`) by a mapping's tag, and reads a tagged mapping as a dict with an
extra key `_tag` ("!Box"); these helpers read and write YAML the same way,
so that a layer can be inspected (its fields named in an error) and
rewritten (`scenario.object_layer`) without losing its tags. In plain PyYAML
rather than pydrake's loader because of what this adds: a bare `!Sphere` read
as `!Sphere {}`, keys kept in their order and flow style on writing.
"""

from __future__ import annotations

import yaml

#: The key under which a tagged mapping keeps its tag ("!Box"), as pydrake's.
TAG_KEY = "_tag"


class _TaggedLoader(yaml.SafeLoader):
    """SafeLoader that reads `!Tag {mapping}` as the mapping plus `_tag` (a
    bare `!Tag` as `!Tag {}`)."""


def _construct_tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.ScalarNode) and node.value == "":
        return {TAG_KEY: "!" + tag_suffix}  # `!Sphere` alone: its defaults
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(
            None, None, f"the tag !{tag_suffix} must be followed by a mapping "
            f"(write !{tag_suffix} {{}} for its defaults)", node.start_mark)
    result = loader.construct_mapping(node, deep=True)
    result[TAG_KEY] = "!" + tag_suffix
    return result


_TaggedLoader.add_multi_constructor("!", _construct_tagged)


class _TaggedDumper(yaml.SafeDumper):
    """SafeDumper that writes a dict holding `_tag` as a tagged mapping."""


def _represent_dict(dumper, data):
    if TAG_KEY in data:
        body = {key: value for key, value in data.items() if key != TAG_KEY}
        return dumper.represent_mapping(str(data[TAG_KEY]), body)
    return dumper.represent_dict(data)


_TaggedDumper.add_representer(dict, _represent_dict)


def load(text_or_stream):
    """Parsed YAML, tagged mappings as dicts with `_tag`.

    Raises:
        yaml.YAMLError: the text does not parse (or a tag is not on a mapping).
    """
    return yaml.load(text_or_stream, Loader=_TaggedLoader)


def dump(tree, *, flow: bool | None = False) -> str:
    """`tree` as YAML text, dicts with `_tag` written as tagged mappings
    (`flow`: PyYAML's default_flow_style)."""
    return yaml.dump(tree, Dumper=_TaggedDumper, default_flow_style=flow, sort_keys=False,
                     width=10**6)


def one_line(value) -> str:
    """A value as one line of YAML (that reads back, with `load`, as the same)."""
    text = dump(value, flow=True).strip()
    return text[:-3].strip() if text.endswith("...") else text
