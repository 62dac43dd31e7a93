"""Exceptions of rtla.

Every validation error is a :class:`ValueError` subclass, so callers can catch the
standard exception; the command-line interface turns it into a one-line message
and exit code 2.
"""

from __future__ import annotations


class ConfigurationError(ValueError):
    """An input (arm spec, goal, start, setting) is invalid; the message names it."""
