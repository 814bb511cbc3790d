"""The sweep's grid: `--grid FIELD=V1,V2,...` options, their Cartesian product,
and each point as a YAML layer over the base scenario. Pure Python and PyYAML
(no drake), so that it can be tested alone.

A FIELD is a dotted scenario path (`controller.step_size`, `seed`); the
values are split at the commas outside brackets, braces and quotes, and each
is read as YAML (`0.25`, `null`, `[0, 0, 0.01]`, a path, a tagged mapping
such as `!Sphere {radius: 0.05}` for `object`). Points are the
product of the options' values in the order given, the first option varying
slowest; point i's folder is `<i>_<slug>`, the slug made of the fields' last
names and the values.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from collections.abc import Sequence

import yaml

from drake_wbgrasp.scenario import tagged_yaml
from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.scenario.yaml_layers import YamlLayer

OPTION = "--grid"
_FIELD_PART = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# PyYAML reads YAML 1.1, where 1e-3 (no dot) is a string; a file read by
# drake's loader would give the number, and so does the grid.
_EXPONENT_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")
_OPENING, _CLOSING = "[{", "]}"
#: A slug's longest value part, and the longest slug, characters.
SLUG_VALUE_CHARS = 24
SLUG_CHARS = 64


@dataclasses.dataclass(frozen=True)
class Axis:
    """One --grid option.

    Attributes:
        field: the dotted scenario path it sets.
        values: its values, as YAML reads them.
        texts: each value as one line of YAML (the CSV's cells).
    """

    field: str
    values: tuple
    texts: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of the grid.

    Attributes:
        index: its place in the grid's order, from 0.
        settings: (field, value) for each axis, in the options' order.
        texts: each value as one line of YAML.
        folder: its results folder's name under points/.
    """

    index: int
    settings: tuple[tuple[str, object], ...]
    texts: tuple[str, ...]
    folder: str

    def layer(self) -> YamlLayer:
        """The point as a YAML layer, applied over the base scenario's."""
        return settings_layer(self.settings)

    def label(self) -> str:
        """`field=value, ...` on one line."""
        return ", ".join(f"{field}={text}"
                         for (field, _), text in zip(self.settings, self.texts))


def value_text(value) -> str:
    """A value as one line of YAML (that reads back as the same value)."""
    return tagged_yaml.one_line(value)


def split_values(text: str) -> list[str]:
    """`text` split at the commas outside brackets, braces and quotes.

    Raises:
        ValueError: an unbalanced bracket or quote.
    """
    parts, depth, quote, start = [], [], None, 0
    for position, char in enumerate(text):
        if quote is not None:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in _OPENING:
            depth.append(_CLOSING[_OPENING.index(char)])
        elif char in _CLOSING:
            if not depth or depth.pop() != char:
                raise ValueError(f"an unmatched {char!r} at character {position + 1}")
        elif char == "," and not depth:
            parts.append(text[start:position])
            start = position + 1
    if quote is not None or depth:
        raise ValueError(f"an unclosed {quote or '[ or {'}")
    return [*parts, text[start:]]


def parse_value(text: str):
    """One value as YAML reads it (1e-3 as a number, as a file would give it).

    Raises:
        ValueError: empty, or not one YAML value.
    """
    text = text.strip()
    if not text:
        raise ValueError("an empty value")
    if _EXPONENT_FLOAT.fullmatch(text):
        return float(text)
    try:
        return tagged_yaml.load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"not one YAML value ({type(error).__name__})") from None


def parse_axis(option: str) -> Axis:
    """One `--grid FIELD=V1,V2,...` option.

    Raises:
        InputError: naming the option's field and value and what is allowed.
    """
    field, equals, values_text = option.partition("=")
    field = field.strip()
    if not equals:
        raise InputError(OPTION, option, "FIELD=V1,V2,... (a dotted scenario path, "
                         "'=', then its values separated by commas)")
    if not all(_FIELD_PART.fullmatch(part) for part in field.split(".")):
        raise InputError(OPTION, field or "''", "a dotted scenario field path such as "
                         "controller.step_size, then =V1,V2,...")
    where = f"{OPTION} {field}"
    try:
        texts = split_values(values_text)
    except ValueError as error:
        raise InputError(where, values_text or "''", f"values separated by commas ({error})"
                         ) from None
    values = []
    for text in texts:
        try:
            values.append(parse_value(text))
        except ValueError as error:
            raise InputError(where, text.strip() or "''", f"a YAML value ({error}); quote "
                             "a value holding a comma, e.g. '[0, 0, 0.01]'") from None
    shown = tuple(value_text(value) for value in values)
    for position, text in enumerate(shown):
        if text in shown[:position]:
            raise InputError(where, text, "each value once (this one is given twice)")
    return Axis(field=field, values=tuple(values), texts=shown)


def check_axes(axes: Sequence[Axis]) -> None:
    """At least one axis; no field given twice or inside another's.

    Raises:
        InputError: naming the field.
    """
    if not axes:
        raise InputError(OPTION, "(missing)", "at least one --grid FIELD=V1,V2,...")
    for position, axis in enumerate(axes):
        for other in axes[:position]:
            if axis.field == other.field:
                raise InputError(f"{OPTION} {axis.field}", axis.texts[0],
                                 "each field in one --grid option (it is given twice)")
            inner, outer = sorted((axis.field, other.field), key=len, reverse=True)
            if inner.startswith(outer + "."):
                raise InputError(f"{OPTION} {inner}", "(inside " + outer + ")",
                                 f"fields that do not overlap ({outer} sets it too)")


def settings_tree(settings: Sequence[tuple[str, object]]) -> dict:
    """(field, value) pairs as one nested mapping ({controller: {step_size: ...}})."""
    tree: dict = {}
    for field, value in settings:
        *parents, leaf = field.split(".")
        node = tree
        for parent in parents:
            node = node.setdefault(parent, {})
        node[leaf] = value
    return tree


def settings_layer(settings: Sequence[tuple[str, object]]) -> YamlLayer:
    """(field, value) pairs as a YAML layer named after --grid."""
    text = tagged_yaml.dump(settings_tree(settings))
    return YamlLayer(label=OPTION, option=OPTION, text=text)


def _slug_value(value, text: str) -> str:
    if isinstance(value, str) and "/" in value.rstrip("/"):
        text = value.rstrip("/").rsplit("/", 1)[1]  # a path: its last name
    slug = re.sub(r"[^A-Za-z0-9.+_-]+", "-", text).strip("-")
    return (slug or "empty")[:SLUG_VALUE_CHARS]


def slug(settings: Sequence[tuple[str, object]], texts: Sequence[str]) -> str:
    """A short name of the settings: `step_size-0.25_radius-0.04`."""
    parts = [f"{field.rsplit('.', 1)[-1]}-{_slug_value(value, text)}"
             for (field, value), text in zip(settings, texts)]
    return "_".join(parts)[:SLUG_CHARS].rstrip("_-")


def grid_points(axes: Sequence[Axis]) -> list[Point]:
    """The Cartesian product of the axes' values, the first axis slowest.

    Raises:
        InputError: see check_axes.
    """
    check_axes(axes)
    combinations = list(itertools.product(*(range(len(axis.values)) for axis in axes)))
    width = max(3, len(str(len(combinations) - 1)))
    points = []
    for index, choice in enumerate(combinations):
        settings = tuple((axis.field, axis.values[i]) for axis, i in zip(axes, choice))
        texts = tuple(axis.texts[i] for axis, i in zip(axes, choice))
        points.append(Point(index=index, settings=settings, texts=texts,
                            folder=f"{index:0{width}d}_{slug(settings, texts)}"))
    return points


def grid_description(axes: Sequence[Axis]) -> list[dict]:
    """The grid as plain data: [{field, values}], for the manifest and sweep.json."""
    return [{"field": axis.field,
             "values": [value if isinstance(value, _JSON_TYPES) else text
                        for value, text in zip(axis.values, axis.texts)],
             "texts": list(axis.texts)} for axis in axes]


# What JSON holds as it is; any other value YAML reads (a date) is kept as text.
_JSON_TYPES = (str, int, float, bool, type(None), list, dict)
