"""Bad input, named in one line: the field, the value, and what is allowed."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: `str()` is `<field>: <value>: <allowed>`.

    Attributes:
        field: what is wrong (a scenario field path such as
            "experiment.trials", or a command-line option such as "--out").
        value: the value given, or None when `allowed` says it all.
        allowed: what would be accepted.
    """

    def __init__(self, field: str, value, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        if value is None:
            super().__init__(f"{field}: {allowed}")
        else:
            super().__init__(f"{field}: {'' if value == '' else value}: {allowed}")

    def line(self) -> str:
        """The line the command prints: `error: <field>: <value>: <allowed>`."""
        if self.value is None:
            return f"error: {self.field}: {self.allowed}"
        value = "''" if self.value == "" else self.value
        return f"error: {self.field}: {value}: {self.allowed}"


def one_line(error: BaseException) -> str:
    """An exception's message on one line (its type name if it has none)."""
    return " ".join(str(error).split()) or type(error).__name__


def prefixed_input_error(error: BaseException, default_field: str) -> InputError:
    """An InputError from a message of the form `<field>: <rest>`; a message
    without a field is put under `default_field`."""
    if isinstance(error, InputError):
        return error
    message = one_line(error)
    field, separator, rest = message.partition(": ")
    if separator and field and " " not in field:
        return InputError(field, None, rest)
    return InputError(default_field, None, message)


def short(text: str, limit: int = 60) -> str:
    """`text` on one line, cut to `limit` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."
