"""The error every layer raises for bad input (a config value, a file, a CLI argument).

It lives in the base layer so that steering, the flow pictures and the running layer all raise
the same type without importing each other.
"""


class ConfigError(ValueError):
    """A config value is missing, unknown, of the wrong type or out of range."""
