"""Errors the user can fix. The CLI prints them as one line and exits with status 2."""

__all__ = ["UserError"]


class UserError(ValueError):
    """Bad input: a file, key or value the user gave. The message names it and what was expected."""
