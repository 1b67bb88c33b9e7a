"""User-facing errors: the CLI prints their message on one line and exits with code 2."""


class ToolkitError(ValueError):
    """A bad input (unknown style or layout, missing or corrupt model, impossible parameter)."""
