"""Playback of joint trajectories on scene arms, in a background thread.

A :class:`Player` plays one or more tracks (an :class:`~rtla.view.scene.ArmNodes` and
its trajectory ``t``, ``q``) at ``speed`` times real time, sending a pose update per
tick at up to ``fps`` ticks per second, with q interpolated linearly between the
trajectory's samples. :meth:`Player.play` shows the first sample at once, in the
caller's thread (a goal move sees the arm react without waiting for a tick), then the
thread takes over. It counts the updates it sends (:attr:`Player.updates_sent`) so
the frame rate can be measured.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rtla.view.scene import ArmNodes


def sample(t: np.ndarray, q: np.ndarray, time_s: float) -> np.ndarray:
    """``q`` ``(M + 1, N)`` at ``time_s``, linearly interpolated (held past the end)."""
    time_s = float(np.clip(time_s, t[0], t[-1]))
    k = int(np.clip(np.searchsorted(t, time_s, side="right") - 1, 0, len(t) - 2))
    span = t[k + 1] - t[k]
    weight = 0.0 if span <= 0 else (time_s - t[k]) / span
    return (1.0 - weight) * q[k] + weight * q[k + 1]


@dataclass(frozen=True, eq=False)
class Track:
    """One arm and the trajectory it plays."""

    nodes: ArmNodes
    t: np.ndarray
    q: np.ndarray


class Player:
    """Plays tracks in a daemon thread.

    Parameters
    ----------
    fps
        Ticks per second while playing.
    speed
        Playback speed (1: real time; 0.5: twice as long).
    loop
        Start again after a pause at the end.
    """

    def __init__(self, fps: float = 60.0, speed: float = 0.5, loop: bool = False) -> None:
        self.fps = fps
        self.speed = speed
        self.loop = loop
        self.updates_sent = 0
        self._tracks: list[Track] = []
        self._parked: list[Track] = []
        self._started = 0.0
        self._wake = threading.Event()
        self._lock = threading.Lock()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="rtla-view-player", daemon=True)
        self._thread.start()

    @property
    def playing(self) -> bool:
        """Whether a motion is being played (not yet at its end)."""
        with self._lock:
            return bool(self._tracks) and self._elapsed() < self._end()

    def _end(self) -> float:
        return max((float(track.t[-1]) for track in self._tracks), default=0.0)

    def _elapsed(self) -> float:
        return (time.perf_counter() - self._started) * self.speed

    def play(self, tracks: Sequence[Track]) -> None:
        """Play ``tracks`` from their start (replacing what was playing)."""
        with self._lock:
            self._tracks = list(tracks)
            self._parked = list(tracks)
            self._started = time.perf_counter()
            for track in self._tracks:
                track.nodes.show(track.q[0])
            self.updates_sent += 1
        self._wake.set()

    def show_at(self, fraction: float) -> None:
        """Stop playing and show every track at ``fraction`` (0..1) of its duration."""
        with self._lock:
            tracks = self._tracks or self._parked
            self._tracks, self._parked = [], tracks
            for track in tracks:
                track.nodes.show(sample(track.t, track.q, fraction * float(track.t[-1])))
            self.updates_sent += 1

    def stop(self) -> None:
        """Stop playing (the arm keeps the pose it has)."""
        with self._lock:
            self._tracks = []

    def replay(self) -> None:
        """Play the last tracks again."""
        tracks = self._tracks or self._parked
        if tracks:
            self.play(tracks)

    def _tick(self) -> bool:
        """Send one update; whether the motion goes on."""
        with self._lock:
            if not self._tracks:
                return False
            elapsed = self._elapsed()
            for track in self._tracks:
                track.nodes.show(sample(track.t, track.q, elapsed))
            self.updates_sent += 1
            if elapsed < self._end():
                return True
            if self.loop and elapsed > self._end() + 1.0:
                self._started = time.perf_counter()
                return True
            return self.loop

    def _run(self) -> None:
        while not self._stop:
            self._wake.wait()
            self._wake.clear()
            next_tick = time.perf_counter()
            while not self._stop and not self._wake.is_set():
                next_tick += 1.0 / self.fps
                if not self._tick():
                    break
                delay = next_tick - time.perf_counter()
                if delay > 0:
                    self._wake.wait(delay)
                else:
                    next_tick = time.perf_counter()

    def close(self) -> None:
        """Stop the thread."""
        self._stop = True
        self._wake.set()
        self._thread.join(timeout=2.0)


__all__ = ["Player", "Track", "sample"]
