"""Validation helpers used at the boundaries (constructors, CLI)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields
from typing import Any, TypeVar

import numpy as np

from rtla.errors import ConfigurationError

SettingsT = TypeVar("SettingsT")


def finite_array(value: object, name: str, *, last_dim: int | None = None) -> np.ndarray:
    """Convert ``value`` to a float array that must be finite.

    Parameters
    ----------
    value
        Anything :func:`numpy.asarray` accepts.
    name
        Name used in error messages, e.g. ``"goal"``.
    last_dim
        If given, the required size of the last axis.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be numeric, got {value!r}") from None
    if array.ndim == 0 and last_dim is not None:
        array = array.reshape(1)
    if last_dim is not None and array.shape[-1] != last_dim:
        raise ConfigurationError(
            f"{name} must have {last_dim} value(s) per entry, got {array.shape[-1]}"
        )
    if not np.all(np.isfinite(array)):
        raise ConfigurationError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return array


def positive(value: float, name: str, *, allow_zero: bool = False) -> float:
    """Check that a scalar is finite and positive (or non-negative)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigurationError(f"{name} must be finite and {bound}, got {value!r}")
    return number


def integer(value: int, name: str, *, minimum: int) -> int:
    """Check that ``value`` is an integer no smaller than ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        if isinstance(value, float) and float(value).is_integer():
            value = int(value)
        else:
            raise ConfigurationError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ConfigurationError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def choice(value: str, name: str, allowed: Sequence[str]) -> str:
    """Check that ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ConfigurationError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return value


def settings_from_kwargs(cls: type[SettingsT], what: str, settings: dict[str, Any]) -> SettingsT:
    """Build the settings dataclass ``cls`` from keywords, naming any unknown one.

    ``what`` names the settings in the message, e.g. ``"PI^BB"``.
    """
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(settings) - known)
    if unknown:
        raise ConfigurationError(
            f"unknown {what} setting(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        )
    return cls(**settings)


def available_memory() -> int:
    """Bytes of memory a process may allocate: physical memory, or less under a
    ``ulimit -v`` (``RLIMIT_AS``)."""
    import os
    import resource

    try:
        physical = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        physical = 2**63
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return min(physical, soft) if soft != resource.RLIM_INFINITY else physical


def human_bytes(count: float) -> str:
    """``1.5 GB``, ``7.3 TB``: a byte count for a message."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(count) < 1000 or unit == "PB":
            return f"{count:.3g} {unit}" if unit != "B" else f"{int(count)} B"
        count /= 1000
    return f"{count:.3g} EB"  # pragma: no cover


def check_memory(needed: float, what: str) -> None:
    """Refuse, before allocating, a size whose arrays cannot fit in memory.

    Raises :class:`ConfigurationError` ``"<what> would need <needed> of memory ..."``
    when ``needed`` bytes exceed :func:`available_memory`.
    """
    available = available_memory()
    if needed > available:
        raise ConfigurationError(
            f"{what} would need about {human_bytes(needed)} of memory; "
            f"{human_bytes(available)} are available"
        )
