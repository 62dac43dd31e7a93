"""Figures of rtla, one module per stage (``reach``, later ``pdff``, ``babble``...).

Only these modules import matplotlib; the core never does. Figures are drawn on
:class:`matplotlib.figure.Figure` objects (no pyplot state) and saved as PNG, so they
work without a display. Importing this package selects the non-interactive Agg
backend unless pyplot is already in use (then the caller's choice is kept).
"""

from __future__ import annotations

import sys

import matplotlib

if "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")

__all__: list[str] = []
