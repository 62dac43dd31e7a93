"""Regenerate the README figure ``docs/figures/reach_human.png``.

    .venv/bin/python examples/reach_figure.py

The 6-DOF "human" arm of the PDFF study learns to reach (0, 0.5) m from the stretched
start, seed 0 (the same job as ``rtla reach --arm human --goal 0 0.5 --seed 0``).
"""

from __future__ import annotations

from pathlib import Path

import rtla
from rtla.plots.reach import motion_figure

OUT = Path(__file__).resolve().parent.parent / "docs" / "figures" / "reach_human.png"


def main(out: Path = OUT) -> Path:
    task = rtla.ReachTask(rtla.arm_from_spec("human"), goal=(0.0, 0.5))
    result = rtla.solve(task, seed=0)
    out.parent.mkdir(parents=True, exist_ok=True)
    motion_figure(task, result).savefig(out, dpi=90)
    print(f"wrote {out} ({out.stat().st_size / 1000:.0f} kB)")
    return out


if __name__ == "__main__":
    main()
