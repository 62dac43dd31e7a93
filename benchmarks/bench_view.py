"""The viewer's speed, measured in a real headless browser: goal move -> arm moving, and
the playback update rate, for the Franka Panda (7 joints) drawn with its URDF meshes.

A Panda reach task model (a nearest-neighbour model of reaches PI^BB learnt from
scratch to goals spread over the workspace by forward kinematics) serves ``rtla view``;
Debian's headless Chromium opens the page (software WebGL). Then, 20 times, the goal is
moved *in the page* (the page sends the message viser's gizmo sends when dragged, near
one of the learnt goals) and the page's own clock times the move against the first
pose of an arm link it receives (the arm starting its motion). The server's side of
the same interval (message handled -> first pose queued) is reported too, and the
playback rate: pose updates the server sent per second while a motion played, and
updates the page received per second. The software-rendering browser takes much of
this machine's two cores, so the moves are repeated with a client that speaks viser's
protocol but draws nothing (the server's own rate), and the server's capacity (poses
sent back to back) is measured last.

Run from the repository root::

    .venv/bin/python benchmarks/bench_view.py [--moves 20] [--screenshot docs/images/viewer.png]

(about 2-3 minutes; needs the view and robots extras and ``chromium``). Writes
``benchmarks/results/view.json`` and ``view.md``; with ``--screenshot`` also the page
as a PNG (the README's picture).
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402
from _report import machine_description, write_report  # noqa: E402
from rtla.rtm.nearest import NearestNeighbourRTM  # noqa: E402
from rtla.sampling import sample_goals  # noqa: E402

#: Targets of issue 14.
LATENCY_TARGET_MS = 100.0
FPS_TARGET = 30.0


def load() -> str:
    """The machine's load averages (``uptime``)."""
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def panda_model(n_goals: int, seed: int) -> tuple[NearestNeighbourRTM, np.ndarray]:
    """A nearest-neighbour model of PI^BB reaches to ``n_goals`` goals (one batch)."""
    arm = rtla.arm_from_spec("panda")
    goals = sample_goals(arm, n_goals, np.random.default_rng(seed))
    starts = np.broadcast_to(arm.default_start(), (n_goals, arm.n_joints))
    result = rtla.solve(rtla.ReachTask(arm, goals, starts), seed=seed)
    model = NearestNeighbourRTM(arm)
    model.fit(goals, starts, np.asarray(result.theta))
    return model, goals[np.asarray(result.success)]


def first_arm_pose_ms(received: list) -> float | None:
    for t, messages in received:
        for message in messages:
            if message.get("type") == "SetPositionMessage" and message["name"].startswith(
                "/arm/frame_"
            ):
                return t
    return None


def arm_update_times(received: list) -> list[float]:
    """Page times of the frames that carried arm poses (one per playback update)."""
    return [
        t
        for t, messages in received
        if any(m.get("name", "").startswith("/arm/frame_") for m in messages)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=20)
    parser.add_argument("--goals", type=int, default=40, help="learnt goals of the model")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--screenshot", type=Path, default=None)
    args = parser.parse_args()

    from rtla.view.app import ReachViewer
    from rtla.view.headless import (
        HeadlessChromium,
        ProtocolClient,
        find_chromium,
        free_port,
        goal_move_message,
    )
    from rtla.view.session import ReachSession
    from rtla.view.settings import ViewSettings

    if find_chromium() is None:
        sys.exit("bench_view: no chromium on PATH (apt-get install chromium)")
    load_before = load()
    started = time.perf_counter()
    model, known = panda_model(args.goals, args.seed)
    model_s = time.perf_counter() - started
    settings = ViewSettings(port=free_port())
    started = time.perf_counter()
    viewer = ReachViewer(ReachSession(model.arm, model), settings)
    startup_s = time.perf_counter() - started
    rng = np.random.default_rng(args.seed + 1)
    latencies, server_ms, sent_rates, page_rates, distances = [], [], [], [], []
    try:
        with HeadlessChromium(size=(1280, 800)) as page:
            started = time.perf_counter()
            page.open(viewer.url)
            page.wait_quiet(2.0)
            page_s = time.perf_counter() - started
            page.dismiss_notifications()
            for move in range(args.moves):
                goal = known[move % len(known)] + rng.normal(scale=0.003, size=3)
                sent_ms, mark = page.send(goal_move_message(goal))
                time.sleep(0.15)
                updates_before, clock = viewer.player.updates_sent, time.perf_counter()
                while viewer.player.playing:
                    time.sleep(0.02)
                played_s = time.perf_counter() - clock
                sent = viewer.player.updates_sent - updates_before
                time.sleep(0.4)
                received = page.received_since(mark)
                first = first_arm_pose_ms(received)
                if first is None:
                    raise RuntimeError(f"move {move}: the page received no arm pose")
                latencies.append(first - sent_ms)
                server_ms.append(1000 * (viewer.last_motion_s - viewer.last_move_s))
                if played_s > 0.2:
                    sent_rates.append(sent / played_s)
                times = arm_update_times(received)
                if len(times) > 2:
                    page_rates.append(1000 * (len(times) - 1) / (times[-1] - times[0]))
                shown = viewer.session.arm.forward(viewer.arm_nodes.shown_q)
                distances.append(float(np.linalg.norm(shown - goal)))
            if args.screenshot is not None:
                viewer.move_goal(known[0])
                time.sleep(3.0)
                page.screenshot(args.screenshot)
        # The server alone: a client that speaks the protocol but renders nothing (the
        # headless browser's software WebGL takes most of this machine's two cores).
        client = ProtocolClient(viewer.url)
        time.sleep(3.0)
        bare_rates, bare_latency = [], []
        for move in range(args.moves):
            goal = known[move % len(known)] + rng.normal(scale=0.003, size=3)
            sent_s, mark = client.send(goal_move_message(goal))
            time.sleep(0.15)
            updates_before, clock = viewer.player.updates_sent, time.perf_counter()
            while viewer.player.playing:
                time.sleep(0.02)
            played_s = time.perf_counter() - clock
            if played_s > 0.2:
                bare_rates.append((viewer.player.updates_sent - updates_before) / played_s)
            time.sleep(0.3)
            first = first_arm_pose_ms(client.received_since(mark))
            if first is not None:
                bare_latency.append(1000 * (first - sent_s))
        client.close()
        # Capacity: configurations posed and sent back to back (no tick schedule).
        configurations = np.random.default_rng(2).uniform(-1, 1, (300, model.arm.n_joints))
        clock = time.perf_counter()
        for q in configurations:
            viewer.arm_nodes.show(q)
        capacity = len(configurations) / (time.perf_counter() - clock)
    finally:
        viewer.close()
    load_after = load()

    latency = np.array(latencies)
    report = {
        "machine": machine_description(),
        "load_before": load_before,
        "load_after": load_after,
        "robot": "panda",
        "body": viewer.body.kind,
        "mesh_triangles": viewer.body.n_faces,
        "model": f"nearest neighbour of {args.goals} PI^BB reaches",
        "model_build_s": model_s,
        "viewer_startup_s": startup_s,
        "page_ready_s": page_s,
        "moves": args.moves,
        "latency_ms_median": float(np.median(latency)),
        "latency_ms_p90": float(np.percentile(latency, 90)),
        "latency_ms_max": float(latency.max()),
        "latency_ms": latencies,
        "server_latency_ms_median": float(np.median(server_ms)),
        "playback_fps_server_median": float(np.median(sent_rates)) if sent_rates else None,
        "playback_fps_page_median": float(np.median(page_rates)) if page_rates else None,
        "player_fps_setting": settings.fps,
        "playback_fps_server_median_no_browser": float(np.median(bare_rates))
        if bare_rates
        else None,
        "latency_ms_median_protocol_client": float(np.median(bare_latency))
        if bare_latency
        else None,
        "pose_updates_per_s_capacity": capacity,
        "final_distance_mm_median": 1000 * float(np.median(distances)),
        "latency_target_ms": LATENCY_TARGET_MS,
        "fps_target": FPS_TARGET,
    }
    report["latency_met"] = report["latency_ms_median"] <= LATENCY_TARGET_MS
    fps = report["playback_fps_server_median"]
    bare = report["playback_fps_server_median_no_browser"]
    report["fps_met"] = fps is not None and fps >= FPS_TARGET
    report["fps_met_no_browser"] = bare is not None and bare >= FPS_TARGET
    fps_page = report["playback_fps_page_median"]
    rows = [
        (
            f"goal move -> arm starts moving, in the page (median of {args.moves} moves)",
            f"{report['latency_ms_median']:.1f} ms (p90 {report['latency_ms_p90']:.1f}, "
            f"max {report['latency_ms_max']:.1f})",
            f"<= {LATENCY_TARGET_MS:g} ms",
            "yes" if report["latency_met"] else "no",
        ),
        (
            "same interval on the server (move handled -> first pose queued)",
            f"{report['server_latency_ms_median']:.1f} ms",
            "",
            "",
        ),
        (
            "playback updates sent by the server per second (median over the moves)",
            "none" if fps is None else f"{fps:.1f}",
            f">= {FPS_TARGET:g}",
            "yes" if report["fps_met"] else "no",
        ),
        (
            "the same with a client that renders nothing (no browser on this machine)",
            "none" if bare is None else f"{bare:.1f}",
            f">= {FPS_TARGET:g}",
            "yes" if report["fps_met_no_browser"] else "no",
        ),
        (
            "goal move -> first arm pose at that client (median)",
            f"{report['latency_ms_median_protocol_client']:.1f} ms",
            "",
            "",
        ),
        (
            "pose updates the server can send back to back (7 moving frames, posed per call)",
            f"{capacity:.0f} per s",
            "",
            "",
        ),
        (
            "playback updates received by the page per second (median)",
            "none" if fps_page is None else f"{fps_page:.1f}",
            "",
            "",
        ),
        (
            "displayed tip to goal after the motion (median)",
            f"{report['final_distance_mm_median']:.2f} mm",
            "",
            "",
        ),
    ]
    table = "\n".join(f"| {' | '.join(row)} |" for row in rows)
    markdown = (
        "# Viewer benchmark (`rtla view`)\n\n"
        f"Machine: {report['machine']}, rtla {rtla.__version__}; Chromium headless, software "
        f"WebGL (SwiftShader). Load before: `{load_before}`; after: `{load_after}`. "
        "Written by `benchmarks/bench_view.py`.\n\n"
        f"Franka Panda, 7 joints, drawn with its URDF meshes ({report['mesh_triangles']:,} "
        f"triangles); model: {report['model']}. Viewer start {startup_s:.1f} s (meshes "
        f"read), page ready {page_s:.1f} s; the player ticks at {settings.fps:g} Hz.\n\n"
        "| measure | value | target | met |\n|---|---|---|---|\n" + table + "\n"
    )
    write_report("view", report, markdown)
    print(markdown)


if __name__ == "__main__":
    main()
