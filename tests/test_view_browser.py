"""rtla view as a person uses it: a real headless Chromium opens the page, the goal is
moved through the page, the arm the page was told to draw reaches it, and a screenshot
shows the arm.

Skipped without viser (the ``view`` extra) or without Debian's ``chromium``.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest

pytest.importorskip("viser")

from conftest import run_rtla
from rtla import arm_from_spec
from rtla.pibb import PIBBSettings
from rtla.rtm.nearest import NearestNeighbourRTM
from rtla.view.app import ReachViewer
from rtla.view.headless import (
    HeadlessChromium,
    find_chromium,
    free_port,
    goal_move_message,
)
from rtla.view.poses import quaternion_matrix
from rtla.view.scene import embed
from rtla.view.session import ReachSession
from rtla.view.settings import ViewSettings

ARM = "planar:0.5,0.3,0.2"
LENGTHS = (0.5, 0.3, 0.2)
GOALS = np.array([[0.4, 0.5], [-0.3, 0.6], [0.2, -0.7]])

needs_chromium = pytest.mark.skipif(find_chromium() is None, reason="no chromium on PATH")


@pytest.fixture(scope="module")
def viewer():
    """A viewer of a 3-link arm with a nearest-neighbour model of three learnt reaches
    (a goal the model knows is reached exactly as it was learnt)."""
    arm = arm_from_spec(ARM)
    learner = ReachSession(arm, pibb=PIBBSettings(updates=60))
    plans = [learner.learn(goal) for goal in GOALS]
    assert all(plan.success for plan in plans)
    model = NearestNeighbourRTM(arm)
    model.fit(
        GOALS, np.broadcast_to(arm.default_start(), (3, 3)), np.stack([p.theta for p in plans])
    )
    shown = ReachViewer(ReachSession(arm, model), ViewSettings(port=free_port(), speed=2.0))
    yield shown
    shown.close()


@pytest.fixture(scope="module")
def page(viewer):
    with HeadlessChromium(size=(1024, 700)) as browser:
        browser.open(viewer.url)
        browser.wait_quiet(1.0)
        browser.dismiss_notifications()
        browser.call("Page.captureScreenshot", timeout=120.0, format="png")  # first render
        yield browser


def wait_until_still(viewer, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    time.sleep(0.2)
    while viewer.player.playing and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)


def displayed_tip(received: list) -> tuple[np.ndarray, float, float]:
    """The tip of the arm as the page was last told to draw it (the last capsule's frame
    pose plus its length along z), and the page times of the first and last pose."""
    position, wxyz, times = {}, {}, []
    for t, messages in received:
        for message in messages:
            name = message.get("name", "")
            if not name.startswith("/arm/frame_"):
                continue
            if message["type"] == "SetPositionMessage":
                position[name] = np.array(message["position"])
                times.append(t)
            elif message["type"] == "SetOrientationMessage":
                wxyz[name] = np.array(message["wxyz"])
    last = f"/arm/frame_{len(LENGTHS)}"
    tip = position[last] + LENGTHS[-1] * quaternion_matrix(wxyz[last])[:, 2]
    return tip, min(times), max(times)


@needs_chromium
@pytest.mark.parametrize("goal_index", [0, 1, 2])
def test_a_goal_moved_in_the_page_is_reached_by_the_displayed_arm(viewer, page, goal_index):
    goal = GOALS[goal_index] + np.array([0.002, -0.001])  # near a learnt goal
    sent_ms, mark = page.send(goal_move_message(embed(goal)))
    wait_until_still(viewer)
    tip, first_ms, _ = displayed_tip(page.received_since(mark))
    radius = viewer.session.radius
    assert np.linalg.norm(tip[:2] - goal) < radius + 0.003  # the learnt reach, 2.2 mm off
    assert tip[2] == pytest.approx(0.0, abs=1e-6)  # a planar arm stays in its plane
    # the server's own record agrees with what the page received
    np.testing.assert_allclose(
        viewer.session.arm.forward(viewer.arm_nodes.shown_q), tip[:2], atol=1e-5
    )
    np.testing.assert_allclose(viewer.goal, goal)
    assert first_ms > sent_ms  # the motion started after the move (its latency: bench_view)


def read_png(path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=int)


@needs_chromium
def test_the_screenshot_shows_the_arm(viewer, page, tmp_path):
    viewer.move_goal(GOALS[1])
    wait_until_still(viewer)
    time.sleep(1.0)
    with_arm = read_png(page.screenshot(tmp_path / "with_arm.png"))
    viewer.arm_nodes.set_visible(False)
    time.sleep(1.0)
    without_arm = read_png(page.screenshot(tmp_path / "without_arm.png"))
    viewer.arm_nodes.set_visible(True)
    assert with_arm.std() > 10  # not a blank canvas
    changed = np.abs(with_arm - without_arm).max(axis=-1) > 40
    assert changed.mean() > 0.002, f"the arm covers {changed.mean():.2%} of the page"
    # what changed is the arm's blue, not the background
    blue = with_arm[changed]
    assert np.median(blue[:, 2] - blue[:, 0]) > 30


def test_cli_serves_the_page_and_prints_its_url(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "rtla", "view", "--arm", ARM, "--port", "0", "--json",
         "--stop-after", "15"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        line = process.stdout.readline()
        payload = json.loads(line)
        assert payload["arm"] == ARM and payload["body"] == "capsules"
        with urllib.request.urlopen(payload["url"], timeout=10) as reply:
            assert reply.status == 200
            assert b"<html" in reply.read().lower()
        assert process.wait(timeout=60) == 0
        assert process.stdout.read() == ""  # one JSON object on stdout, nothing else
    finally:
        if process.poll() is None:
            process.kill()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "give --arm SPEC"),
        (("--arm", ARM, "--port", "70000"), "--port must be 0..65535"),
        (("--model", "/nonexistent/model"), "--model /nonexistent/model: no such directory"),
        (("--arm", "planar:-1"), "link lengths must be finite and > 0"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(args, message):
    process = run_rtla("view", *args, "--stop-after", "0.1")
    assert process.returncode == 2
    assert message in process.stderr and "Traceback" not in process.stderr


def test_refine_simulate_and_export_act_on_the_shown_plan(viewer, tmp_path):
    from dataclasses import replace

    viewer.settings = replace(viewer.settings, export_dir=str(tmp_path / "export"))
    predicted = viewer.move_goal([0.41, 0.49])
    refined = viewer.refine()
    assert refined.source == "refined" and viewer.plan is refined
    assert refined.cost <= predicted.cost
    np.testing.assert_allclose(refined.start, predicted.start)
    written = viewer.export()
    assert written[0].name == "trajectory.csv" and all(p.is_file() for p in written)
    table = np.loadtxt(written[0], delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[-1, 1:4], refined.q[-1])
    if importlib.util.find_spec("mujoco") is None:
        return
    simulated = viewer.simulate()
    assert simulated.source == "mujoco" and viewer.sim_nodes is not None
    np.testing.assert_allclose(simulated.theta, refined.theta)
    wait_until_still(viewer)
    # the simulated arm, beside the plan, ends where MuJoCo's roll-out ends
    np.testing.assert_allclose(viewer.sim_nodes.shown_q, simulated.q[-1])
    np.testing.assert_allclose(viewer.arm_nodes.shown_q, refined.q[-1])


def test_babble_layer_replays_stored_reaches(viewer, tmp_path):
    from rtla.predict import predict_reaches
    from rtla.view.babble import BabbleLayer, read_store

    out = tmp_path / "babble"
    process = run_rtla(
        "babble", "--arm", ARM, "--goals", "8", "--chunk-size", "8", "--updates", "20",
        "--model", "nearest", "--backend", "serial", "--no-plots", "--out", str(out),
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    layer = BabbleLayer(viewer, out, n_map=30)
    solved = read_store(out)
    assert len(layer.goals) == len(solved) == 8
    # the error map is the model's one-shot error, as rtla predict computes it
    reference = predict_reaches(viewer.session.model, layer.map_goals[:, :2])
    np.testing.assert_allclose(layer.map_error, reference.outcome["distance"])
    layer.replay_stored(3)
    wait_until_still(viewer)
    shown = viewer.session.arm.forward(viewer.arm_nodes.shown_q)
    np.testing.assert_allclose(shown, solved.final_position[3], atol=1e-9)
    assert viewer.plan.source == "store"


@pytest.fixture(scope="module")
def learner_viewer():
    arm = arm_from_spec(ARM)
    session = ReachSession(arm, pibb=PIBBSettings(updates=40))
    shown = ReachViewer(session, ViewSettings(port=free_port(), speed=2.0))
    yield shown
    shown.close()


@needs_chromium
def test_the_learn_button_in_the_page_learns_the_reach(learner_viewer):
    """Without a model, a click on Learn in the page runs PI^BB from scratch; the page
    is shown the mean's reach after every update, then the learnt motion."""
    viewer = learner_viewer
    viewer.move_goal([0.3, 0.6])
    with HeadlessChromium(size=(1024, 700)) as browser:
        browser.open(viewer.url)
        browser.wait_quiet(1.0)
        mark = browser.received_count()
        browser.click_button("Learn with PI^BB")
        deadline = time.monotonic() + 60
        while (viewer.plan is None or viewer.plan.source != "pibb") and time.monotonic() < deadline:
            time.sleep(0.2)
        wait_until_still(viewer)
        received = browser.received_since(mark)
    plan = viewer.plan
    assert plan is not None and plan.source == "pibb" and plan.updates == 40
    assert plan.success
    tip, _, _ = displayed_tip(received)
    assert np.linalg.norm(tip[:2] - [0.3, 0.6]) == pytest.approx(plan.distance_m, abs=1e-5)
    updates = sum(
        1
        for _, messages in received
        for m in messages
        if m.get("type") == "GuiUpdateMessage" and "PI^BB update" in str(m.get("updates"))
    )
    assert updates >= 30  # the live status line, update after update (40: one frame each)
