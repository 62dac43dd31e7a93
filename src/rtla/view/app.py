"""The reach viewer: a viser server showing an arm that reaches for a draggable goal.

:class:`ReachViewer` puts together the scene (:mod:`rtla.view.scene`), the GUI
(:mod:`rtla.view.panels`), the playback thread (:mod:`rtla.view.player`) and the
computations (:class:`~rtla.view.session.ReachSession`). Dragging the goal gizmo calls
:meth:`ReachViewer.move_goal` with the gizmo's position, as a script or a test may do:
with a model the reach is predicted at once (one-shot) and played; without one the
goal waits for the Learn button (:meth:`ReachViewer.learn`), which shows the mean's
reach after every PI^BB update. Every long action runs in its own thread, so the
server keeps answering.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from rtla.view.body import arm_body
from rtla.view.panels import Panels
from rtla.view.player import Player, Track
from rtla.view.scene import ArmNodes, add_goal, add_workspace, embed, set_path
from rtla.view.session import Plan, ReachSession
from rtla.view.settings import ViewSettings


def import_viser() -> Any:
    """The viser module, or a clear error naming the extra that brings it."""
    try:
        import viser
    except ImportError:
        from rtla.errors import ConfigurationError

        raise ConfigurationError(
            "rtla view needs the 'view' extra: pip install 'rtla[view]'"
        ) from None
    return viser


def initial_goal(session: ReachSession) -> np.ndarray:
    """A reachable goal to start with: the tip of a posture a little off the start."""
    arm = session.arm
    low, high = arm.sampling_range().T
    q = np.clip(session.start + 0.35 * (high - low) / (2 * np.pi), low, high)
    return np.asarray(arm.forward(q), dtype=float)


class ReachViewer:
    """A running viewer of one arm (and optionally a model).

    Parameters
    ----------
    session
        The arm, model and settings.
    settings
        Server and playback settings (:class:`~rtla.view.settings.ViewSettings`).
    """

    def __init__(self, session: ReachSession, settings: ViewSettings | None = None) -> None:
        viser = import_viser()
        self.session = session
        self.settings = settings or ViewSettings()
        arm = session.arm
        with contextlib.redirect_stdout(sys.stderr):  # viser's banner: not on stdout
            self.server = viser.ViserServer(
                host=self.settings.host, port=self.settings.port, verbose=False
            )
        self.server.scene.set_up_direction("+z")
        self.body = arm_body(arm, meshes=self.settings.meshes)
        self.workspace = add_workspace(self.server, arm)
        self.arm_nodes = ArmNodes(self.server, self.body, "/arm")
        self._frame_camera()
        self.sim_offset = np.array([0.0, 1.6 * float(arm.reach), 0.0])
        self.sim_nodes: ArmNodes | None = None
        self.goal = initial_goal(session)
        self.gizmo = add_goal(self.server, arm, self.goal, session.radius)
        self.gizmo.on_update(self._on_gizmo)
        self.player = Player(fps=self.settings.fps, speed=self.settings.speed)
        self.panels = Panels(
            self.server,
            {
                "learn": lambda: self._in_thread(self.learn),
                "refine": lambda: self._in_thread(self.refine),
                "simulate": lambda: self._in_thread(self.simulate),
                "export": lambda: self._in_thread(self.export),
                "replay": self.player.replay,
                "speed": self._set_speed,
                "scrub": self.player.show_at,
            },
            has_model=session.model is not None,
            speed=self.settings.speed,
        )
        self.arm_nodes.show(session.start)
        self.plan: Plan | None = None
        self._lock = threading.Lock()
        self._busy = False
        #: perf_counter of the last goal move received and of the motion it started.
        self.last_move_s = 0.0
        self.last_motion_s = 0.0
        if session.model is not None:
            self.move_goal(self.goal)

    def _frame_camera(self) -> None:
        """Look at the workspace from the front, a little above (planar: from above)."""
        centre = np.array([self.workspace[axis] for axis in ("x", "y", "z")])
        radius = self.workspace["outer"]
        if self.session.arm.dim == 2:
            eye = centre + radius * np.array([0.0, -0.9, 2.1])
        else:
            eye = centre + radius * np.array([1.05, -1.15, 0.45])
        self.server.initial_camera.position = eye
        self.server.initial_camera.look_at = centre
        self.server.gui.configure_theme(show_share_button=False, control_width="medium")

    # ----------------------------------------------------------------- server
    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """The page to open in a browser."""
        host = self.settings.host if self.settings.host not in ("0.0.0.0", "") else "127.0.0.1"
        return f"http://{host}:{self.port}/"

    def close(self) -> None:
        """Stop playback and the server."""
        self.player.close()
        with contextlib.redirect_stdout(sys.stderr):
            self.server.stop()

    # ------------------------------------------------------------------ goals
    def _on_gizmo(self, event: Any) -> None:
        received = time.perf_counter()
        position = np.asarray(event.target.position, dtype=float)
        self.move_goal(position[: self.session.arm.dim], received_s=received, from_gizmo=True)

    def move_goal(
        self, goal: Any, *, received_s: float | None = None, from_gizmo: bool = False
    ) -> Plan | None:
        """Move the goal (as a drag of the gizmo does); with a model, predict the reach
        and play it. Returns the plan, or ``None`` without a model."""
        self.last_move_s = time.perf_counter() if received_s is None else received_s
        goal = np.asarray(goal, dtype=float).reshape(-1)[: self.session.arm.dim]
        self.goal = goal
        if not from_gizmo:
            self.gizmo.position = embed(goal)
        outside = self.session.outside(goal)
        if self.session.model is None:
            note = f" ({1000 * outside:.0f} mm outside the reachable set)" if outside else ""
            self.panels.say(f"goal {np.round(goal, 3).tolist()} m{note}: press Learn")
            return None
        with self._lock:
            plan = self.session.predict(goal)
            self.show_plan(plan)
        note = f"; {1000 * outside:.0f} mm outside the reachable set" if outside else ""
        self.panels.say(f"goal {np.round(goal, 3).tolist()} m{note}")
        self.panels.show(plan, self.session.radius, self.session.execution(plan))
        return plan

    def show_plan(self, plan: Plan, simulated: Plan | None = None) -> None:
        """Play ``plan`` (and a simulated motion beside it)."""
        tracks = [Track(self.arm_nodes, plan.t, plan.q)]
        if simulated is not None and self.sim_nodes is not None:
            tracks.append(Track(self.sim_nodes, simulated.t, simulated.q))
        self.player.play(tracks)
        self.server.flush()  # the first pose goes out now, not at the end of a window
        self.last_motion_s = time.perf_counter()
        self.plan = plan
        set_path(self.server, "/path", self.session.arm.forward(plan.q))

    # ---------------------------------------------------------------- actions
    def _in_thread(self, action: Any) -> None:
        if self._busy:
            return
        threading.Thread(target=action, daemon=True).start()

    def _set_speed(self, speed: float) -> None:
        self.player.speed = speed

    def _run(self, label: str, work: Any) -> Any:
        self._busy = True
        self.panels.busy(True)
        self.panels.say(label)
        try:
            return work()
        finally:
            self._busy = False
            self.panels.busy(False)

    def learn(self) -> Plan:
        """Learn the reach to the current goal with PI^BB from scratch, showing the
        mean's reach (its final posture and path) after every update."""
        total = self.session.pibb.updates
        self.player.stop()
        frame_s, shown = 1.0 / self.settings.fps, [0.0]

        def on_update(update: int, plan: Plan) -> None:
            self.arm_nodes.show(plan.q[-1])
            set_path(self.server, "/path", self.session.arm.forward(plan.q))
            self.panels.say(
                f"PI^BB update {update}/{total}: the mean's reach ends "
                f"{1000 * plan.distance_m:.1f} mm from the goal"
            )
            # every update its own frame: sent now, and shown for at least one frame
            # (a planar arm learns faster than the page draws; viser would merge them)
            self.server.flush()
            wait = shown[0] + frame_s - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            shown[0] = time.perf_counter()

        plan = self._run("learning ...", lambda: self.session.learn(self.goal, on_update))
        self.show_plan(plan)
        self.panels.say(f"learnt in {plan.compute_s:.2f} s")
        self.panels.show(plan, self.session.radius, self.session.execution(plan))
        return plan

    def refine(self) -> Plan | None:
        """Refine the shown plan with PI^BB and play the result."""
        if self.plan is None:
            self.panels.say("nothing to refine: move the goal or learn first")
            return None
        base = self.plan
        updates = self.settings.refine_updates
        plan = self._run("refining ...", lambda: self.session.refine(base, updates))
        self.show_plan(plan)
        self.panels.say(f"refined with {updates} PI^BB updates")
        self.panels.show(plan, self.session.radius, self.session.execution(plan))
        return plan

    def simulate(self) -> Plan | None:
        """Run the shown plan in MuJoCo and play the simulated motion beside it."""
        if self.plan is None:
            self.panels.say("nothing to run: move the goal or learn first")
            return None
        base = self.plan
        simulated = self._run("simulating in MuJoCo ...", lambda: self.session.simulate(base))
        if self.sim_nodes is None:
            self.sim_nodes = ArmNodes(self.server, self.body, "/simulated", self.sim_offset)
        self.server.scene.add_icosphere(
            "/simulated/goal",
            radius=self.session.radius,
            color=(214, 39, 40),
            opacity=0.3,
            position=embed(base.goal),
        )
        self.show_plan(base, simulated)
        self.panels.say(
            f"beside the plan: MuJoCo ends {1000 * simulated.distance_m:.1f} mm from the goal "
            f"(the plan {1000 * base.distance_m:.1f} mm)"
        )
        return simulated

    def export(self) -> list[Path]:
        """Write the shown plan's trajectory files into the export directory."""
        if self.plan is None:
            self.panels.say("nothing to export: move the goal or learn first")
            return []
        base = self.plan
        out = Path(self.settings.export_dir)
        written = self._run("exporting ...", lambda: self.session.export(base, out))
        self.panels.say("exported: " + ", ".join(str(p) for p in written))
        return written


__all__ = ["ReachViewer", "import_viser", "initial_goal"]
