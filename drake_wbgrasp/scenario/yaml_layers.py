"""A typed schema loaded from YAML in layers, with errors that name the field.

A layer is a YAML file, YAML text, or a command-line shortcut turned into YAML
(`--trials 2` is `experiment: {trials: 2}`); `load_layers` applies them in
order with pydrake's `yaml_load_typed`, each over the result of the ones
before (Drake's hardware_sim loads its scenario the same way).

pydrake's messages do not always name the field at fault, so a layer that
fails is walked against the schema (`find_bad_field`: each key loaded on its
own) to find the first key the schema lacks or the first value it cannot
load; the error is an `InputError` naming the field, the value and what is
allowed there.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from collections.abc import Callable, Sequence

import yaml
from pydrake.common.yaml import yaml_load_typed

from drake_wbgrasp.scenario import tagged_yaml
from drake_wbgrasp.scenario.errors import InputError, one_line, short


@dataclasses.dataclass(frozen=True, kw_only=True)
class YamlLayer:
    """One layer of YAML, applied over the layers before it.

    Attributes:
        label: how its errors name it: a file's path, "--scenario-text", or a
            shortcut's option ("--trials").
        option: the command-line option it came from ("--scenario",
            "--scenario-text", "--trials", ...).
        text: the YAML (None for a file).
        filename: the YAML file (None for text).
        field: for a shortcut, the field path it sets ("experiment.trials").
        typed: for a shortcut, the text typed after the option (its errors
            show this, not the YAML made from it).
    """

    label: str
    option: str
    text: str | None = None
    filename: str | None = None
    field: str | None = None
    typed: str | None = None

    def tree(self):
        """The layer parsed as plain YAML (a tagged mapping as a dict with
        `_tag`, as pydrake reads it); None if it cannot be read."""
        try:
            if self.filename is not None:
                with open(self.filename, encoding="utf-8") as stream:
                    return tagged_yaml.load(stream)
            return tagged_yaml.load(self.text or "")
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            return None


# A shortcut's text goes into the YAML as it was typed when it is one plain
# word (so that YAML reads 2, 0.04, 3e-2 or "many" as it would in a file);
# anything else is quoted, so that it cannot add keys.
_PLAIN_WORD = re.compile(r"[A-Za-z0-9_.+\-]+")


def option_layer(option: str, field: str, typed: str) -> YamlLayer:
    """A command-line shortcut as a YAML layer.

    Args:
        option: the option, e.g. "--trials".
        field: the field path it sets, e.g. "experiment.trials".
        typed: the text given after it.
    """
    value = typed if _PLAIN_WORD.fullmatch(typed) else yaml.safe_dump(
        typed, default_style="'").strip().removesuffix("...").strip()
    *parents, leaf = field.split(".")
    text = f"{leaf}: {value}"
    for parent in reversed(parents):
        text = f"{parent}: {{{text}}}"
    return YamlLayer(label=option, option=option, text=text + "\n", field=field,
                     typed=typed)


def load_layers(schema, defaults, layers: Sequence[YamlLayer],
                prepare: Callable | None = None):
    """Applies each layer over `defaults` in order (yaml_load_typed).

    Args:
        schema: the dataclass type.
        defaults: what the first layer is applied over.
        layers: the layers, in order.
        prepare: if given, `prepare(layer, result so far)` is the layer
            loaded (a rewrite such as `scenario.object_layer`).

    Returns:
        The loaded object (not validated beyond the schema's types).

    Raises:
        InputError: naming the layer, the field, the value and what is
            allowed, for the first layer that does not load.
    """
    result = defaults
    for layer in layers:
        if layer.filename is None and not (layer.text or "").strip():
            continue
        if prepare is not None:
            layer = prepare(layer, result)
        try:
            result = yaml_load_typed(schema=schema, filename=layer.filename,
                                     data=layer.text, defaults=result)
        except Exception as error:  # pydrake's reader raises several kinds.
            raise _layer_error(schema, layer, error) from None
    return result


def name_by_option(error: InputError, layers: Sequence[YamlLayer]) -> InputError:
    """An error about a field a shortcut set, renamed after the shortcut
    (`experiment.trials: 0: ...` becomes `--trials: 0: ...`)."""
    for layer in reversed(layers):
        if layer.field is not None and layer.field == error.field:
            return InputError(layer.option, layer.typed, error.allowed)
    return error


def _layer_error(schema, layer: YamlLayer, error: BaseException) -> InputError:
    """Why a layer did not load, as `<field>: <value>: <allowed>`."""
    if isinstance(error, OSError):
        return InputError(layer.option, layer.filename,
                          f"a readable YAML file ({error.strerror or error})")
    if isinstance(error, yaml.YAMLError):
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        value = layer.filename if layer.filename is not None else short(layer.text or "")
        return InputError(layer.option, value, f"valid YAML (it does not parse{at})")
    tree = layer.tree()
    problem = find_bad_field(schema, tree) if tree is not None else None
    if problem is None:
        return InputError(layer.label, None, one_line(error))
    path, value, allowed = problem
    if value is UNKNOWN_KEY:
        return InputError(layer.label, path, allowed)
    if layer.typed is not None:
        return InputError(layer.label, layer.typed, allowed)
    if not path:  # The whole document is of the wrong kind.
        return InputError(layer.label, yaml_value(value), allowed)
    return InputError(path, yaml_value(value), f"{allowed} (in {layer.label})")

# --- Finding the field at fault. -------------------------------------------------

#: `find_bad_field`'s value for a key the schema does not have.
UNKNOWN_KEY = object()


def schema_fields(schema) -> dict[str, object] | None:
    """{field name: type} of a dataclass or pydrake-bound struct; else None."""
    if not isinstance(schema, type):
        return None
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints.get(f.name, f.type) for f in dataclasses.fields(schema)}
    fields = getattr(schema, "__fields__", None)
    if isinstance(fields, tuple) and fields and all(hasattr(f, "name") for f in fields):
        return {f.name: f.type for f in fields}
    return None


def describe_type(schema) -> str:
    """What a value of `schema` looks like, in words ("a whole number")."""
    origin = typing.get_origin(schema)
    if origin in (list, tuple):
        arguments = typing.get_args(schema)
        return f"a list, each {describe_type(arguments[0])}" if arguments else "a list"
    if _is_union(schema):
        return "a mapping tagged with its type, one of " + ", ".join(
            "!" + getattr(t, "__name__", str(t)) for t in typing.get_args(schema))
    words = {bool: "true or false", int: "a whole number", float: "a number",
             str: "a string"}
    if schema in words:
        return words[schema]
    fields = schema_fields(schema)
    if fields is not None:
        return "a mapping with keys " + ", ".join(fields)
    return getattr(schema, "__name__", str(schema))


def _is_union(schema) -> bool:
    return typing.get_origin(schema) in (typing.Union, types.UnionType)


def _union_member(schema, node):
    """The type of a union a (tagged) mapping loads as: its tag's, or the
    first; None for a tag the union lacks."""
    members = typing.get_args(schema)
    tag = node.get(tagged_yaml.TAG_KEY) if isinstance(node, dict) else None
    if tag is None:
        return members[0]
    return next((t for t in members if "!" + getattr(t, "__name__", "") == tag), None)


def _loads_alone(schema, key, value) -> bool:
    try:
        yaml_load_typed(schema=schema, data=tagged_yaml.dump({key: value}), defaults=schema())
    except Exception:  # pydrake raises RuntimeError, ValueError or TypeError.
        return False
    return True


def find_bad_field(schema, node, path: str = ""):
    """The first key or value of `node` (parsed YAML) that `schema` cannot load.

    Args:
        schema: a dataclass or pydrake-bound struct type.
        node: the parsed YAML document (or a part of it).
        path: the field path of `node` ("" at the top).

    Returns:
        (field path, value, what is allowed), the value being UNKNOWN_KEY
        for a key the schema lacks (then "allowed" lists the keys); or None
        if every key loads on its own.
    """
    fields = schema_fields(schema)
    if fields is None:
        return None
    if not isinstance(node, dict):
        return path, node, describe_type(schema)
    for key, value in node.items():
        here = f"{path}.{key}" if path else str(key)
        if key == tagged_yaml.TAG_KEY and path:
            continue  # a union member's tag, checked where the union is
        if key not in fields:
            where = f"a key of {path}" if path else "a scenario key"
            return here, UNKNOWN_KEY, f"not {where}; allowed: {', '.join(fields)}"
        if _loads_alone(schema, key, value):
            continue
        field_type = fields[key]
        if _is_union(field_type):
            member = _union_member(field_type, value)
            if member is None:
                return here, value.get(tagged_yaml.TAG_KEY), describe_type(field_type)
            if isinstance(value, dict) and schema_fields(member) is not None:
                return (find_bad_field(member, value, here)
                        or (here, value, describe_type(member)))
            return here, value, describe_type(field_type)
        if schema_fields(field_type) is not None:
            return (find_bad_field(field_type, value, here)
                    or (here, value, describe_type(field_type)))
        arguments = typing.get_args(field_type)
        if (typing.get_origin(field_type) is list and arguments and isinstance(value, list)
                and schema_fields(arguments[0]) is not None):
            for index, element in enumerate(value):
                problem = find_bad_field(arguments[0], element, f"{here}[{index}]")
                if problem is not None:
                    return problem
        return here, value, describe_type(field_type)
    return None


def yaml_value(value) -> str:
    """A parsed YAML value as it would be written, on one short line."""
    return short(tagged_yaml.one_line(value))
