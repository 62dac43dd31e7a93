"""The viewer's parts that need no browser: bodies, poses, session, panels, babble colours."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import FAST
from rtla import arm_from_spec
from rtla.execute.formats import read_trajectory_text
from rtla.pibb import PIBBSettings
from rtla.predict import predict_reaches
from rtla.view.poses import axis_motion, position_wxyz, quaternion_matrix, quaternion_wxyz

trimesh = pytest.importorskip("trimesh")

from rtla.view.babble import error_colors, nearest_to_ray, outcome_colors  # noqa: E402
from rtla.view.body import CapsuleBody, UrdfBody, arm_body  # noqa: E402
from rtla.view.panels import outcome_markdown  # noqa: E402
from rtla.view.session import ReachSession  # noqa: E402
from rtla.view.urdf_visuals import read_visual_tree, resolve_mesh_path  # noqa: E402

ARM = "planar:0.5,0.3,0.2"
angles = st.floats(-np.pi, np.pi, allow_nan=False)


def rotation_from_euler(a: float, b: float, c: float) -> np.ndarray:
    """Rz(a) Ry(b) Rx(c), by hand."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rx = np.array([[1, 0, 0], [0, cc, -sc], [0, sc, cc]])
    return rz @ ry @ rx


@FAST
@given(angles, angles, angles)
def test_quaternions_round_trip(a, b, c):
    rotation = rotation_from_euler(a, b, c)
    wxyz = quaternion_wxyz(rotation)
    assert np.linalg.norm(wxyz) == pytest.approx(1.0)
    assert wxyz[0] >= 0
    np.testing.assert_allclose(quaternion_matrix(wxyz), rotation, atol=1e-9)


@FAST
@given(angles)
def test_axis_motion_is_a_turn_about_the_axis(angle):
    about_z = axis_motion(np.array([0.0, 0.0, 1.0]), np.array([angle]), prismatic=False)[0]
    np.testing.assert_allclose(about_z[:3, :3], rotation_from_euler(angle, 0, 0), atol=1e-12)
    slide = axis_motion(np.array([0.0, 1.0, 0.0]), np.array([angle]), prismatic=True)[0]
    np.testing.assert_allclose(slide[:3, 3], [0.0, angle, 0.0])


@FAST
@given(st.lists(angles, min_size=3, max_size=3))
def test_capsules_follow_the_planar_arm(q):
    """Each capsule runs from one joint to the next: its frame sits on the joint, its z
    axis times its length lands on the next joint (the tip for the last one)."""
    arm = arm_from_spec(ARM)
    body = CapsuleBody(arm)
    frames = body.frames(np.array(q))
    points = np.asarray(arm.joint_positions(np.array(q)))
    lengths = [0.5, 0.3, 0.2]
    for n, length in enumerate(lengths):
        frame = frames[n + 1]
        np.testing.assert_allclose(frame[:2, 3], points[n], atol=1e-12)
        np.testing.assert_allclose((frame[:3, 3] + length * frame[:3, 2])[:2], points[n + 1])
        assert frame[2, 3] == 0.0
    tip = frames[-1][:3, 3] + 0.2 * frames[-1][:3, 2]
    np.testing.assert_allclose(tip[:2], arm.forward(np.array(q)), atol=1e-12)


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_urdf_meshes_ride_on_the_chains_link_frames(robot):
    """The viewer's own walk through the URDF tree poses each moving link exactly where
    SerialChain.link_frames does (an independent recursion)."""
    pytest.importorskip("example_robot_data")
    arm = arm_from_spec(robot)
    body = arm_body(arm)
    assert body.kind == "meshes"
    q = np.random.default_rng(1).uniform(-1.5, 1.5, (6, arm.n_joints))
    np.testing.assert_allclose(body.frames(q)[:, 1:], arm.link_frames(q)[:, :-1], atol=1e-12)
    names = {part.name.rsplit("_", 1)[0] for part in body.parts}
    first_link = arm.urdf_source[1]
    assert first_link in names and len(names) >= arm.n_joints + 1
    assert body.n_faces > 10_000  # the robot's meshes, not primitives


def test_package_paths_resolve_offline():
    pytest.importorskip("example_robot_data")
    arm = arm_from_spec("panda")
    urdf = arm.urdf_source[0]
    found = resolve_mesh_path(
        "package://example-robot-data/robots/panda_description/meshes/visual/link3.dae",
        __import__("pathlib").Path(urdf),
    )
    assert found is not None and found.is_file() and found.name == "link3.dae"
    _, visuals, collisions = read_visual_tree(urdf)
    assert visuals["panda_link3"][0].path is not None
    assert collisions["panda_link3"][0].path.suffix == ".stl"


MESHLESS_URDF = """<robot name="two">
  <link name="base"/><link name="upper"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="tip"/>
    <origin xyz="0.4 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
</robot>"""


def test_meshless_urdf_is_drawn_as_capsules(tmp_path):
    path = tmp_path / "two.urdf"
    path.write_text(MESHLESS_URDF)
    arm = arm_from_spec(f"urdf:{path}:base:tip")
    body = arm_body(arm)
    assert isinstance(body, CapsuleBody)
    q = np.array([0.3, -0.2])
    frames = body.frames(q)
    assert body.n_frames == 2  # one capsule: from the first joint (at 0) to the tip
    np.testing.assert_allclose(frames[1][:3, 3], 0.0, atol=1e-12)
    direction = arm.forward(q) / np.linalg.norm(arm.forward(q))
    np.testing.assert_allclose(frames[1][:3, 2], direction, atol=1e-12)
    with_box = MESHLESS_URDF.replace(
        '<link name="upper"/>',
        '<link name="upper"><visual><geometry><box size="0.4 0.05 0.05"/></geometry>'
        "</visual></link>",
    )
    path.write_text(with_box)
    assert isinstance(arm_body(arm_from_spec(f"urdf:{path}:base:tip")), UrdfBody)


def test_position_wxyz_of_a_batch():
    poses = np.broadcast_to(np.eye(4), (5, 2, 4, 4)).copy()
    poses[..., :3, 3] = np.arange(30).reshape(5, 2, 3)
    position, wxyz = position_wxyz(poses)
    assert position.shape == (5, 2, 3) and wxyz.shape == (5, 2, 4)
    np.testing.assert_allclose(wxyz, np.broadcast_to([1.0, 0, 0, 0], (5, 2, 4)))


@pytest.fixture(scope="module")
def nearest_model():
    from rtla.rtm.nearest import NearestNeighbourRTM

    arm = arm_from_spec(ARM)
    session = ReachSession(arm, pibb=PIBBSettings(updates=40))
    goals = np.array([[0.4, 0.5], [-0.3, 0.6], [0.2, -0.7]])
    plans = [session.learn(goal) for goal in goals]
    model = NearestNeighbourRTM(arm)
    starts = np.broadcast_to(arm.default_start(), (3, 3))
    model.fit(goals, starts, np.stack([p.theta for p in plans]))
    return model, goals, plans


def test_predict_is_the_library_prediction(nearest_model):
    model, _, _ = nearest_model
    session = ReachSession(model.arm, model)
    plan = session.predict([0.39, 0.51])
    reference = predict_reaches(model, np.array([[0.39, 0.51]]))
    np.testing.assert_allclose(plan.theta, reference.thetas[0])
    assert plan.distance_m == pytest.approx(float(reference.outcome["distance"][0]))
    np.testing.assert_allclose(plan.q[-1], reference.outcome["final_configuration"][0])
    assert plan.source == "model" and plan.updates == 0


def test_learn_reports_the_mean_after_every_update():
    arm = arm_from_spec(ARM)
    session = ReachSession(arm, pibb=PIBBSettings(updates=15))
    seen = []
    plan = session.learn([0.3, 0.6], lambda update, mean: seen.append((update, mean)))
    assert [u for u, _ in seen] == list(range(1, 16))
    np.testing.assert_allclose(seen[-1][1].theta, plan.theta)
    final_position = arm.forward(seen[-1][1].q[-1])
    assert np.linalg.norm(final_position - [0.3, 0.6]) == pytest.approx(plan.distance_m)
    assert seen[-1][1].distance_m < seen[0][1].distance_m


def test_export_writes_trajectories_rtla_reads_back(nearest_model, tmp_path):
    model, goals, _ = nearest_model
    session = ReachSession(model.arm, model)
    plan = session.predict(goals[0])
    written = session.export(plan, tmp_path)
    assert [p.name for p in written] == [
        "trajectory.csv",
        "trajectory_1000hz.csv",
        "trajectory_1000hz.json",
        "joint_trajectory.yaml",
    ]
    for path in written[1:]:
        trajectory = read_trajectory_text(path.read_text(), str(path))
        np.testing.assert_allclose(trajectory.q[-1], plan.q[-1], atol=1e-9)
        assert trajectory.t[-1] == pytest.approx(plan.duration_s)
    table = np.loadtxt(written[0], delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 1:4], plan.q)


def test_outcome_markdown_shows_the_plan(nearest_model):
    model, goals, _ = nearest_model
    session = ReachSession(model.arm, model)
    plan = session.predict(goals[1])
    text = outcome_markdown(plan, session.radius, session.execution(plan))
    assert f"{1000 * plan.distance_m:.2f} mm" in text
    assert ("**yes**" in text) == plan.success
    for term in ("reach", "comfort", "acceleration", "limits", "rest", "limits held"):
        assert term in text
    assert "0.500 s" in text


def test_babble_colours_and_picking():
    radius = 0.01
    colours = outcome_colors(np.array([0.001, 0.01, 0.1, 1.0]), radius)
    assert tuple(colours[0]) == (44, 160, 44)
    assert tuple(colours[1]) == (255, 160, 40) and tuple(colours[2]) == (140, 20, 20)
    assert tuple(colours[3]) == (140, 20, 20)
    mapped = error_colors(np.array([1e-4, 0.001, 0.1, 5.0]), radius)
    assert tuple(mapped[0]) == tuple(mapped[1]) == (40, 60, 200)
    assert tuple(mapped[2]) == tuple(mapped[3]) == (250, 220, 30)
    points = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    index, gap = nearest_to_ray(points, [0.0, 2.0, 5.0], [0.0, -0.2, -1.0])  # through (0,1,0)
    assert index == 1 and gap == pytest.approx(0.0, abs=1e-12)
    index, gap = nearest_to_ray(points, [0.1, 0.0, 5.0], [0.0, 0.0, -1.0])  # beside (0,0,1)
    assert index == 2 and gap == pytest.approx(0.1)


class RecordingNodes:
    """Stands in for scene nodes: poses are the configurations themselves."""

    def __init__(self) -> None:
        self.shown: list[np.ndarray] = []

    def poses(self, q):
        q = np.asarray(q, dtype=float)
        return q[..., None, :], q[..., None, :]

    def show(self, q, poses=None):
        self.shown.append(np.asarray(q, dtype=float).copy())


def test_player_plays_the_motion_forward_and_ends_on_its_last_sample():
    from rtla.view.player import Player, Track

    t = np.linspace(0.0, 0.3, 16)
    q = np.stack([np.sin(t), t**2], axis=-1)
    nodes = RecordingNodes()
    player = Player(fps=60.0, speed=1.0)
    try:
        player.play([Track(nodes, t, q)])
        deadline = time.monotonic() + 10.0
        while player.playing and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.1)
    finally:
        player.close()
    shown = np.array(nodes.shown)
    np.testing.assert_allclose(shown[0], q[0])
    np.testing.assert_allclose(shown[-1], q[-1])
    assert len(shown) >= 3 and player.updates_sent == len(shown)
    assert np.all(np.diff(shown[:, 1]) >= 0)  # t**2 grows: the motion only goes forward
    # every pose shown lies on the trajectory (q2 = q1's time squared, interpolated)
    np.testing.assert_allclose(
        shown[:, 1], np.interp(np.arcsin(shown[:, 0]), t, q[:, 1]), atol=2e-3
    )
