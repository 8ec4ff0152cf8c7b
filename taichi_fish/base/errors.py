"""The error every layer raises for bad input (a config value, a file, a CLI argument).

It lives in the base layer so that steering, the flow pictures and the running layer all raise
the same type without importing each other.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A config value is missing, unknown, of the wrong type or out of range, or an input file
    is broken.

    ``problems`` lists every problem found, one line each (``section.key``, the value, what is
    allowed); the message is those lines, under a count when there are several, after
    ``where`` (e.g. the config file) when given.
    """

    def __init__(self, message: str = "", problems: list[str] | None = None, where: object = None):
        self.problems = list(problems) if problems else [message]
        if problems and not message:
            n = len(self.problems)
            message = self.problems[0] if n == 1 else f"{n} problems:\n" + "\n".join(
                f"  {p}" for p in self.problems)
        if where is not None:
            message = f"{where}: {message}"
        super().__init__(message)


class BadFileError(ConfigError):
    """An input file (checkpoint, snapshot, grid field, config) that cannot be used: the message
    names the file and what is wrong with it."""

    def __init__(self, path: object, what: str):
        self.path = path
        super().__init__(f"{path}: {what}")
