"""Playback of joint trajectories on scene arms, in a background thread.

A :class:`Player` plays one or more tracks (an :class:`~rtla.view.scene.ArmNodes` and
its trajectory ``t``, ``q``) at ``speed`` times real time, sending a pose update per
tick at up to ``fps`` ticks per second, with q interpolated linearly between the
trajectory's samples (the poses of a fine grid of times are computed once per
motion, in one batched call, so a tick only sends them). :meth:`Player.play` shows the
first sample at once, in the caller's thread (a goal move sees the arm react without
waiting for a tick), then the thread takes over. It counts the updates it sends
(:attr:`Player.updates_sent`) so the frame rate can be measured.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rtla.view.scene import ArmNodes


@dataclass(frozen=True, eq=False)
class Track:
    """One arm and the trajectory it plays."""

    nodes: ArmNodes
    t: np.ndarray
    q: np.ndarray


class _Posed:
    """A track's poses on a fine time grid, computed once (one batched call) so that
    a tick only sends them."""

    def __init__(self, track: Track, density: int = 4) -> None:
        self.track = track
        t, q = np.asarray(track.t, dtype=float), np.asarray(track.q, dtype=float)
        self.duration = float(t[-1])
        self.times = np.linspace(t[0], t[-1], max(2, density * len(t)))
        self.q = np.stack([np.interp(self.times, t, q[:, n]) for n in range(q.shape[1])], -1)
        self.positions, self.wxyz = track.nodes.poses(self.q)

    def show(self, time_s: float) -> None:
        k = int(np.clip(np.searchsorted(self.times, time_s), 0, len(self.times) - 1))
        self.track.nodes.show(self.q[k], (self.positions[k], self.wxyz[k]))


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
        self._tracks: list[_Posed] = []
        self._parked: list[_Posed] = []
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
        return max((track.duration for track in self._tracks), default=0.0)

    def _elapsed(self) -> float:
        return (time.perf_counter() - self._started) * self.speed

    def play(self, tracks: Sequence[Track]) -> None:
        """Play ``tracks`` from their start (replacing what was playing)."""
        with self._lock:
            for track in tracks:  # the first pose at once, the grid after
                track.nodes.show(track.q[0])
            self._started = time.perf_counter()
            self.updates_sent += 1
        posed = [_Posed(track) for track in tracks]
        with self._lock:
            self._tracks = posed
            self._parked = list(posed)
        self._wake.set()

    def show_at(self, fraction: float) -> None:
        """Stop playing and show every track at ``fraction`` (0..1) of its duration."""
        with self._lock:
            tracks = self._tracks or self._parked
            self._tracks, self._parked = [], tracks
            for track in tracks:
                track.show(fraction * track.duration)
            self.updates_sent += 1

    def stop(self) -> None:
        """Stop playing (the arm keeps the pose it has)."""
        with self._lock:
            self._tracks = []

    def replay(self) -> None:
        """Play the last tracks again."""
        with self._lock:
            tracks = self._tracks or self._parked
            if tracks:
                self._tracks = list(tracks)
                self._started = time.perf_counter()
        self._wake.set()

    def _tick(self) -> bool:
        """Send one update; whether the motion goes on."""
        with self._lock:
            if not self._tracks:
                return False
            elapsed = self._elapsed()
            for track in self._tracks:
                track.show(elapsed)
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


__all__ = ["Player", "Track"]
