"""The viewer's GUI panels: what a reach achieved, and the buttons that act on it.

:class:`Panels` adds, on a viser server's GUI: a status line, the outcome of the plan
shown (final distance, success, cost terms, whether every limit holds, duration,
compute time) as a markdown table, the playback controls (speed, a time scrubber,
replay) and the buttons (learn with PI^BB, refine, run in MuJoCo when MuJoCo is
installed, export the trajectory). The buttons call back into
:class:`~rtla.view.app.ReachViewer`; :func:`outcome_markdown` is the text of the
outcome table (plain data in, so it is tested without a server).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from typing import Any

from rtla.view.session import Execution, Plan

#: What each source of a plan is called in the panel.
SOURCE_NAMES = {
    "model": "model, one-shot",
    "pibb": "PI^BB from scratch",
    "refined": "refined with PI^BB",
    "mujoco": "MuJoCo (servo-driven arm)",
    "store": "babbling store",
}


def outcome_markdown(plan: Plan, radius: float, execution: Execution | None = None) -> str:
    """The outcome table of ``plan`` (R_c ``radius`` in m)."""
    verdict = "**yes**" if plan.success else "**no**"
    rows = [
        ("plan", SOURCE_NAMES.get(plan.source, plan.source)),
        ("final distance", f"{1000 * plan.distance_m:.2f} mm (R_c {1000 * radius:.1f} mm)"),
        ("success", verdict),
        ("cost", f"{plan.cost:.4g}"),
    ]
    rows += [(f"&nbsp; {term}", f"{value:.4g}") for term, value in plan.costs.items()]
    if execution is not None:
        held = "yes" if execution.limits_hold else "no: " + "; ".join(execution.violations[:2])
        rows.append(("limits held", held))
        rows.append(("duration", f"{execution.duration_s:.3f} s"))
    else:
        rows.append(("duration", f"{plan.duration_s:.3f} s"))
    rows.append(("computed in", f"{1000 * plan.compute_s:.2f} ms"))
    if plan.updates:
        rows.append(("PI^BB updates", str(plan.updates)))
    return "| | |\n|---|---|\n" + "\n".join(f"| {name} | {value} |" for name, value in rows)


def mujoco_available() -> bool:
    """Whether the MuJoCo button can be offered (the ``mujoco`` extra is installed)."""
    return importlib.util.find_spec("mujoco") is not None


class Panels:
    """The GUI of one viewer.

    Parameters
    ----------
    server
        The ``viser.ViserServer``.
    actions
        Callbacks by button: ``learn``, ``refine``, ``simulate``, ``export``,
        ``replay``; ``speed`` takes the new speed and ``scrub`` a fraction 0..1.
    has_model
        Whether a model predicts the reaches (else Learn is the main action).
    speed
        Initial playback speed.
    """

    def __init__(
        self,
        server: Any,
        actions: dict[str, Callable[..., None]],
        *,
        has_model: bool,
        speed: float,
    ) -> None:
        gui = server.gui
        how = (
            "Drag the goal: the model predicts the reach (one-shot) and the arm plays it."
            if has_model
            else "Drag the goal, then **Learn with PI^BB** (no model: learnt from scratch)."
        )
        self.status = gui.add_markdown(how)
        with gui.add_folder("Reach"):
            self.outcome = gui.add_markdown("no reach yet")
        with gui.add_folder("Actions"):
            self.learn = gui.add_button("Learn with PI^BB", hint="PI^BB from scratch, live")
            self.refine = gui.add_button("Refine", hint="PI^BB updates from the shown plan")
            self.simulate = gui.add_button(
                "Run in MuJoCo",
                hint="the plan tracked by the servo-driven arm, shown beside it",
                visible=mujoco_available(),
            )
            self.export = gui.add_button("Export trajectory", hint="rtla's trajectory files")
        with gui.add_folder("Playback"):
            self.speed = gui.add_slider("speed", 0.1, 2.0, 0.1, speed)
            self.scrub = gui.add_slider("time", 0.0, 1.0, 0.01, 0.0)
            self.replay = gui.add_button("Replay")
        self.learn.on_click(lambda _: actions["learn"]())
        self.refine.on_click(lambda _: actions["refine"]())
        self.simulate.on_click(lambda _: actions["simulate"]())
        self.export.on_click(lambda _: actions["export"]())
        self.replay.on_click(lambda _: actions["replay"]())
        self.speed.on_update(lambda _: actions["speed"](float(self.speed.value)))
        self.scrub.on_update(lambda _: actions["scrub"](float(self.scrub.value)))

    def show(self, plan: Plan, radius: float, execution: Execution | None = None) -> None:
        """Show the outcome of ``plan``."""
        self.outcome.content = outcome_markdown(plan, radius, execution)

    def say(self, text: str) -> None:
        """Replace the status line."""
        self.status.content = text

    def busy(self, busy: bool) -> None:
        """Disable the buttons while a long action runs."""
        for button in (self.learn, self.refine, self.simulate, self.export):
            button.disabled = busy


__all__ = ["SOURCE_NAMES", "Panels", "mujoco_available", "outcome_markdown"]
