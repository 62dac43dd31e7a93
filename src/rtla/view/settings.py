"""Settings of the viewer (``rtla view``): one place for every default."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ViewSettings:
    """How ``rtla view`` serves and plays.

    Parameters
    ----------
    host
        Address the viewer's web server listens on (127.0.0.1: this machine only).
    port
        TCP port of the web server (0: any free port).
    fps
        Pose updates per second sent while a motion plays.
    speed
        Playback speed (1: real time; 0.5: a 0.5 s reach plays in 1 s).
    refine_updates
        PI^BB updates of the Refine button.
    export_dir
        Directory the Export button writes the trajectory files into.
    meshes
        Draw a URDF robot with its meshes (off: capsules, lighter for slow machines).
    error_map_goals
        Goals of a model's error map over the workspace (``--babble``).
    """

    host: str = "127.0.0.1"
    port: int = 8080
    fps: float = 60.0
    speed: float = 0.5
    refine_updates: int = 20
    export_dir: str = "view-output"
    meshes: bool = True
    error_map_goals: int = 400


__all__ = ["ViewSettings"]
