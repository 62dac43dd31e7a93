"""What the benchmark scripts share: the machine line and writing JSON + markdown.

Import it after the script has pinned the BLAS thread pools (numpy is imported here).
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def machine_description() -> str:
    """``"x86_64 <processor>, 2 cores"``."""
    return (
        f"{platform.machine()} {platform.processor() or ''}".strip() + f", {os.cpu_count()} cores"
    )


def write_report(name: str, report: dict, markdown: str) -> None:
    """Write ``results/NAME.json`` and ``results/NAME.md`` and say where."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(report, indent=2) + "\n")
    (RESULTS / f"{name}.md").write_text(markdown)
    print(f"wrote {RESULTS / f'{name}.json'} and {RESULTS / f'{name}.md'}")


def merged_arm_rows(name: str, measured: list[dict], n_goals: int, order: list[str]) -> list[dict]:
    """The rows of ``results/NAME.json`` with the arms just ``measured`` replaced (a run of
    some arms keeps the others' rows, if they were measured on as many goals), sorted by
    ``order`` (arm specs)."""
    previous = RESULTS / f"{name}.json"
    if not previous.exists():
        return measured
    old = json.loads(previous.read_text())
    if old.get("n_goals") != n_goals:
        return measured
    fresh = {arm["arm"] for arm in measured}
    arms = [a for a in old["arms"] if a["arm"] not in fresh] + measured
    arms.sort(key=lambda a: order.index(a["arm"]) if a["arm"] in order else len(order))
    return arms


def success_cell(metrics: dict) -> str:
    """A table cell: success within R_c (median / p95 distance in mm)."""
    return (
        f"{100 * metrics['success_rate']:.1f} % ({1000 * metrics['median_distance_m']:.1f} / "
        f"{1000 * metrics['p95_distance_m']:.1f} mm)"
    )
