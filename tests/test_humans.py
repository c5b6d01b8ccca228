"""Motion-captured people: body size, path following, clip interpolation, feet, sitting, heading."""

from __future__ import annotations

import importlib.util
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

pybullet = pytest.importorskip("pybullet")
pybullet_data = pytest.importorskip("pybullet_data")

from simbench.humans import Humanoid, PersonSpec  # noqa: E402
from simbench.mocap import load_clip  # noqa: E402

URDF = Path(pybullet_data.getDataPath()) / "humanoid" / "humanoid.urdf"
WALK = Path(pybullet_data.getDataPath()) / "data" / "motions" / "humanoid3d_walk.txt"

L_PATH = ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0))


@pytest.fixture(scope="module")
def walker():
    with Humanoid(PersonSpec(id=3, waypoints_m=L_PATH, speed_m_s=1.2, start_s=0.5)) as h:
        yield h


@pytest.fixture(scope="module")
def sitter():
    spec = PersonSpec(id=4, waypoints_m=((1.0, 1.0), (3.0, 1.0)), speed_m_s=1.0, sit_at_end=True,
                      final_heading_rad=math.pi / 2, seat_height_m=0.45, height_m=1.80)
    with Humanoid(spec) as h:
        yield h


def _urdf_standing_height_m() -> float:
    """Standing height of the humanoid with all joints at zero, summed from the URDF text (x 0.25)."""
    root = ET.fromstring(URDF.read_bytes().rstrip(b"\x00"))  # the shipped file ends in a NUL byte
    joint_y = {j.get("name"): float(j.find("origin").get("xyz").split()[1]) for j in root.iter("joint")}
    links = {lk.get("name"): lk for lk in root.iter("link")}

    def collision(name):
        col = links[name].find("collision")
        return float(col.find("origin").get("xyz").split()[1]), col.find("geometry")[0]

    head_y, head = collision("neck")
    foot_y, foot = collision("right_ankle")
    top = joint_y["chest"] + joint_y["neck"] + head_y + float(head.get("radius"))
    bottom = joint_y["right_knee"] + joint_y["right_ankle"] + foot_y - float(foot.get("size").split()[1]) / 2
    return 0.25 * (top - bottom)


def _polyline_distance(points: np.ndarray, path) -> np.ndarray:
    """Distance of each (x, y) point to the polyline."""
    pts = np.asarray(path, dtype=float)
    best = np.full(len(points), np.inf)
    for a, b in zip(pts[:-1], pts[1:]):
        ab = b - a
        u = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + u[:, None] * ab), axis=1))
    return best


def test_model_height_is_the_urdf_standing_height_and_body_is_scaled_to_height_m(walker):
    assert walker.model_height == pytest.approx(_urdf_standing_height_m(), rel=1e-6)
    for height_m in (1.55, 1.75, 1.95):
        with Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0), (1.0, 0.0)), height_m=height_m, start_s=1.0)) as h:
            z = h.vertices_at(0.0)[:, 2]  # standing before the start
            assert z.max() - z.min() == pytest.approx(height_m, rel=0.03)
            # walking with bent knees and a bobbing pelvis stays a little below the standing height
            top = h.vertices_at(1.6)[:, 2].max()
            assert 0.95 * height_m < top <= height_m


def test_position_follows_the_waypoints_at_the_path_speed(walker):
    spec = walker.spec
    length_m = 7.0
    t_arrive = spec.start_s + length_m / spec.speed_m_s
    times = np.linspace(0.0, t_arrive + 1.0, 801)
    pos = np.array([walker.position_at(t) for t in times])
    assert np.all(_polyline_distance(pos[:, :2], L_PATH) < 1e-9)
    np.testing.assert_allclose(pos[times <= spec.start_s, :2], [[0.0, 0.0]] * np.sum(times <= spec.start_s), atol=1e-12)
    np.testing.assert_allclose(pos[times >= t_arrive, :2][-1], [4.0, 3.0], atol=1e-12)
    walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1))])
    moving = (times > spec.start_s + 0.1) & (times < t_arrive)
    expected = spec.speed_m_s * (times[moving] - spec.start_s)
    np.testing.assert_allclose(walked[moving], expected, rtol=0.02)
    # body centre height: the pelvis of a walking person, about half the body height
    assert np.all((pos[:, 2] > 0.45 * spec.height_m) & (pos[:, 2] < 0.6 * spec.height_m))


def _frame_values(pose) -> np.ndarray:
    """A Pose in the clip's frame order (scalar-first quaternions, sign fixed to w >= 0)."""
    def wxyz(q):
        q = np.array([q[3], q[0], q[1], q[2]])
        return q if q[0] >= 0 else -q
    q = pose.joint_quat
    a = pose.joint_angle_rad
    parts = [pose.root_position, wxyz(pose.root_quat), wxyz(q[0]), wxyz(q[1]), wxyz(q[2]), [a[0]], wxyz(q[3]),
             wxyz(q[4]), [a[1]], wxyz(q[5]), [a[2]], wxyz(q[6]), wxyz(q[7]), [a[3]]]
    return np.concatenate([np.ravel(p) for p in parts])


def test_clip_interpolation_at_frame_times_returns_the_frames():
    frames = np.array(json.loads(WALK.read_text())["Frames"])
    clip = load_clip("walk")
    assert clip.num_frames == len(frames) and frames.shape[1] == 44
    t_k = np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])
    for k in range(len(frames) - 1):
        expected = frames[k, 1:].copy()
        for i in (3, 7, 11, 15, 20, 24, 29, 34, 38):  # quaternion starts in frame[1:]
            q = expected[i : i + 4] / np.linalg.norm(expected[i : i + 4])
            expected[i : i + 4] = q if q[0] >= 0 else -q
        np.testing.assert_allclose(_frame_values(clip.pose_at(t_k[k])), expected, atol=1e-9)


def _load_pose_interpolator():
    path = Path(pybullet.__file__).parent / "pybullet_envs" / "deep_mimic" / "env" / "humanoid_pose_interpolator.py"
    if not path.is_file():
        pytest.skip("pybullet_envs DeepMimic interpolator not installed")
    spec = importlib.util.spec_from_file_location("humanoid_pose_interpolator", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.HumanoidPoseInterpolator()


def test_clip_interpolation_between_frames_matches_pybullets_interpolator():
    """Between frames: the same pose as pybullet's own HumanoidPoseInterpolator.Slerp."""
    interp = _load_pose_interpolator()
    client = pybullet.connect(pybullet.DIRECT)
    try:
        frames = json.loads(WALK.read_text())["Frames"]
        clip = load_clip("walk")
        for k, f in ((0, 0.25), (7, 0.5), (20, 0.9), (36, 0.4)):
            t = clip.frame_times_s[k] + f * frames[k][0]
            ref = np.array(interp.Slerp(f, frames[k], frames[k + 1], pybullet))  # xyzw quaternions
            pose = clip.pose_at(t)
            ours = np.concatenate([pose.root_position, pose.root_quat, pose.joint_quat[0], pose.joint_quat[1],
                                   pose.joint_quat[2], [pose.joint_angle_rad[0]], pose.joint_quat[3], pose.joint_quat[4],
                                   [pose.joint_angle_rad[1]], pose.joint_quat[5], [pose.joint_angle_rad[2]],
                                   pose.joint_quat[6], pose.joint_quat[7], [pose.joint_angle_rad[3]]])
            quat_starts = (3, 7, 11, 15, 20, 24, 29, 34, 38)
            for i in quat_starts:  # same rotation: |<q_ours, q_ref / |q_ref|>| = 1
                q_ref = ref[i : i + 4] / np.linalg.norm(ref[i : i + 4])
                assert abs(float(ours[i : i + 4] @ q_ref)) == pytest.approx(1.0, abs=1e-6)
            scalars = [0, 1, 2, 19, 28, 33, 42]
            np.testing.assert_allclose(ours[scalars], ref[scalars], atol=1e-9)
    finally:
        pybullet.disconnect(client)


def test_clip_wraps_with_the_root_progressing_each_cycle():
    clip = load_clip("walk")
    a = clip.pose_at(0.3)
    b = clip.pose_at(0.3 + 2 * clip.duration_s)
    np.testing.assert_allclose(b.root_position - a.root_position, 2 * clip.cycle_displacement, atol=1e-9)
    np.testing.assert_allclose(b.joint_angle_rad, a.joint_angle_rad, atol=1e-9)


def test_feet_stay_on_the_floor_while_walking(walker):
    spec = walker.spec
    t_arrive = spec.start_s + 7.0 / spec.speed_m_s
    times = np.arange(spec.start_s, t_arrive + 1.0, 0.05)
    lows = np.array([walker.vertices_at(t)[:, 2].min() for t in times])
    np.testing.assert_allclose(lows, 0.0, atol=0.03)
    steady = lows[(times > spec.start_s + 0.4) & (times < t_arrive - 0.4)]  # away from the blends
    assert steady.min() > -0.002 and steady.max() < 0.012


@pytest.mark.parametrize("speed_m_s", [0.7, 1.6])
def test_cadence_matches_speed_so_the_planted_foot_does_not_slide(speed_m_s):
    """A foot on the ground moves far slower than the body: cadence follows the path speed."""
    with Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0), (10.0, 0.0)), speed_m_s=speed_m_s)) as h:
        feet = [np.flatnonzero(h.vertex_link == h.link_names.index(n)) for n in ("right_ankle", "left_ankle")]
        dt = 0.02
        times = np.arange(1.0, 5.0, dt)
        verts = np.array([h.vertices_at(t) for t in times])
        for idx in feet:
            centre = verts[:, idx].mean(axis=1)  # (T, 3) foot box centre
            low = verts[:, idx, 2].min(axis=1)
            planted = low < np.quantile(low, 0.3)
            speed = np.linalg.norm(np.diff(centre[:, :2], axis=0), axis=1) / dt
            planted_pairs = planted[:-1] & planted[1:]
            assert planted_pairs.sum() > 10
            # a clip played at its own rate would slide at |speed - 1.06 m/s| (>= 0.34 * speed here)
            assert np.median(speed[planted_pairs]) < 0.2 * speed_m_s


def test_heading_follows_the_path_direction(walker):
    spec = walker.spec
    assert walker.heading_at(spec.start_s + 1.5) == pytest.approx(0.0, abs=1e-12)  # first leg, +x
    assert walker.heading_at(spec.start_s + 5.5 / spec.speed_m_s) == pytest.approx(math.pi / 2, abs=1e-12)
    assert walker.heading_at(0.0) == pytest.approx(0.0, abs=1e-12)  # standing, facing the first leg
    # at the corner the heading turns in between, never outside the two directions
    h = [walker.heading_at(spec.start_s + a / spec.speed_m_s) for a in np.linspace(3.5, 4.5, 21)]
    assert np.all(np.diff(h) >= -1e-12) and 0.0 <= min(h) and max(h) <= math.pi / 2 + 1e-12
    # the moving direction of the body centre agrees with the heading on the legs
    for t in (spec.start_s + 1.5, spec.start_s + 5.5 / spec.speed_m_s):
        d = walker.position_at(t + 0.01)[:2] - walker.position_at(t - 0.01)[:2]
        assert math.atan2(d[1], d[0]) == pytest.approx(walker.heading_at(t), abs=1e-9)


def test_the_body_faces_its_heading():
    """The feet point forward: foot boxes lie ahead of the ankle joints along the heading."""
    heading = 0.7
    wp = ((1.0, 2.0), (1.0 + 3 * math.cos(heading), 2.0 + 3 * math.sin(heading)))
    with Humanoid(PersonSpec(id=1, waypoints_m=wp, start_s=5.0)) as h:
        v = h.vertices_at(0.0)
        feet = np.isin(h.vertex_link, [h.link_names.index("right_ankle"), h.link_names.index("left_ankle")])
        toes = v[feet][:, :2].mean(axis=0) - h.position_at(0.0)[:2]
        assert math.atan2(toes[1], toes[0]) == pytest.approx(heading, abs=0.05)
        # the right leg is on the right: right of the heading is (sin h, -cos h)
        right = v[h.vertex_link == h.link_names.index("right_knee")][:, :2].mean(axis=0) - h.position_at(0.0)[:2]
        assert right @ np.array([math.sin(heading), -math.cos(heading)]) > 0.05


def test_the_sitting_person_ends_on_the_seat(sitter):
    spec = sitter.spec
    stand_top = sitter.vertices_at(0.0)[:, 2].max()
    stand_pelvis = sitter.position_at(0.0)
    t_end = 2.0 + 1.0 + spec.sit_duration_s + 0.5  # walk 2 m at 1 m/s, turn, sit, then some
    seated = sitter.vertices_at(t_end)
    pelvis = sitter.position_at(t_end)
    thigh_radius_m = 0.25 * 0.22 * sitter.scale  # URDF thigh capsule radius, scaled
    assert pelvis[2] == pytest.approx(spec.seat_height_m + thigh_radius_m, abs=0.01)
    np.testing.assert_allclose(pelvis[:2], [3.0, 1.0], atol=1e-9)
    # torso upright on the seat: the top drops by as much as the pelvis
    assert stand_top - seated[:, 2].max() == pytest.approx(stand_pelvis[2] - pelvis[2], abs=0.02)
    # the thighs rest on the seat, the feet on the floor, the knees forward
    thighs = np.isin(sitter.vertex_link, [sitter.link_names.index("right_hip"), sitter.link_names.index("left_hip")])
    assert seated[thighs, 2].min() == pytest.approx(spec.seat_height_m, abs=0.015)
    assert seated[:, 2].min() == pytest.approx(0.0, abs=0.01)
    knees = seated[np.isin(sitter.vertex_link, [sitter.link_names.index("right_knee"),
                                               sitter.link_names.index("left_knee")])]
    forward = knees[knees[:, 2] > 0.35][:, :2].mean(axis=0) - pelvis[:2]
    assert math.atan2(forward[1], forward[0]) == pytest.approx(spec.final_heading_rad, abs=0.05)
    assert sitter.heading_at(t_end) == pytest.approx(spec.final_heading_rad, abs=1e-12)
    # and it stays seated
    np.testing.assert_array_equal(sitter.vertices_at(t_end + 10.0), seated)


def test_sitting_down_is_gradual_with_the_feet_on_the_floor(sitter):
    spec = sitter.spec
    times = np.linspace(3.0, 3.0 + spec.sit_duration_s + 1.0, 40)
    z = np.array([sitter.position_at(t)[2] for t in times])
    assert np.all(np.diff(z) <= 1e-9)  # the pelvis only goes down
    assert np.max(-np.diff(z)) < 0.1  # no jumps (40 samples over 2.5 s)
    lows = [sitter.vertices_at(t)[:, 2].min() for t in times]
    np.testing.assert_allclose(lows, 0.0, atol=0.03)


def test_vertices_are_deterministic_and_independent_of_call_order():
    spec = PersonSpec(id=2, waypoints_m=L_PATH, speed_m_s=1.4, sit_at_end=True)
    times = [0.3, 2.7, 1.1, 9.0, 2.7]
    with Humanoid(spec) as a, Humanoid(spec) as b:
        va = [a.vertices_at(t) for t in times]
        vb = [b.vertices_at(t) for t in reversed(times)][::-1]
        for x, y in zip(va, vb):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(va[1], va[4])
        mesh = a.mesh_at(2.7)
        np.testing.assert_array_equal(mesh.vertices, va[1])
        np.testing.assert_array_equal(mesh.faces, a.faces)


def test_mesh_is_a_set_of_closed_link_primitives(walker):
    mesh = walker.mesh_at(1.3)
    parts = mesh.split(only_watertight=False)
    assert len(parts) == len(walker.link_names)  # one primitive per link of this URDF
    assert all(p.is_watertight for p in parts)
    assert all(p.volume > 0 for p in parts)  # outward normals, so ray casts see the outside
    assert mesh.vertices.shape == (walker.num_vertices, 3)


def test_people_of_a_scene_do_not_interfere():
    """Several humanoids at once: each its own pybullet client, same result as alone."""
    s1 = PersonSpec(id=1, waypoints_m=((0.0, 0.0), (5.0, 0.0)))
    s2 = PersonSpec(id=2, waypoints_m=((5.0, 1.0), (0.0, 1.0)), speed_m_s=0.9, height_m=1.6)
    with Humanoid(s1) as alone:
        v_alone = alone.vertices_at(1.7)
    with Humanoid(s1) as a, Humanoid(s2) as b:
        b.vertices_at(1.7)
        np.testing.assert_array_equal(a.vertices_at(1.7), v_alone)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(id=0), "id"),
        (dict(waypoints_m=()), "waypoints_m"),
        (dict(waypoints_m=((0.0, float("nan")),)), "waypoints_m"),
        (dict(speed_m_s=0.0), "speed_m_s"),
        (dict(height_m=-1.0), "height_m"),
        (dict(reflectance=1.5), "reflectance"),
        (dict(sit_duration_s=0.0), "sit_duration_s"),
        (dict(id="1"), "id"),
        (dict(speed_m_s="fast"), "speed_m_s"),
        (dict(sit_at_end="yes"), "sit_at_end"),
        (dict(final_heading_rad=float("inf")), "final_heading_rad"),
    ],
)
def test_bad_person_specs_are_refused_naming_the_field(kwargs, field):
    args = dict(id=1, waypoints_m=((0.0, 0.0), (1.0, 0.0)))
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        PersonSpec(**args)


def test_a_seat_out_of_reach_is_refused():
    with pytest.raises(ValueError, match="seat_height_m 1.2 m is out of reach"):
        Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0),), sit_at_end=True, seat_height_m=1.2))


def test_unknown_clip_is_refused():
    with pytest.raises(ValueError, match="no such motion clip"):
        Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0),), clip="moonwalk"))


def test_a_person_with_one_waypoint_stands_there():
    with Humanoid(PersonSpec(id=1, waypoints_m=((2.0, -1.0),), final_heading_rad=1.0)) as h:
        for t in (0.0, 3.0):
            np.testing.assert_allclose(h.position_at(t)[:2], [2.0, -1.0])
            assert h.heading_at(t) == pytest.approx(1.0)
        assert h.vertices_at(3.0)[:, 2].min() == pytest.approx(0.0, abs=1e-9)


def _max_joint_angle_deg(a, b) -> float:
    from scipy.spatial.transform import Rotation

    qa = np.vstack([a.root_quat, a.joint_quat])
    qb = np.vstack([b.root_quat, b.joint_quat])
    return float(np.degrees((Rotation.from_quat(qa).inv() * Rotation.from_quat(qb)).magnitude()).max())


def test_loop_closure_removes_the_jump_at_the_wrap_and_keeps_frame_zero():
    from scipy.spatial.transform import Rotation

    upper = ("chest", "neck", "right_shoulder", "right_elbow", "left_shoulder", "left_elbow")
    raw = load_clip("walk")
    closed = load_clip("walk", close_loop=upper)
    end = raw.duration_s - 1e-9

    def angles_deg(a, b):  # per rotation channel: root, then SPHERICAL_JOINTS
        qa = np.vstack([a.root_quat, a.joint_quat])
        qb = np.vstack([b.root_quat, b.joint_quat])
        return np.degrees((Rotation.from_quat(qa).inv() * Rotation.from_quat(qb)).magnitude())

    upper_rot = [1, 2, 5, 8]  # chest, neck, right_shoulder, left_shoulder
    legs_rot = [0, 3, 4, 6, 7]  # root, hips, ankles
    assert angles_deg(raw.pose_at(end), raw.pose_at(0.0))[upper_rot].max() > 20.0  # the recorded clip jumps
    assert angles_deg(closed.pose_at(end), closed.pose_at(0.0))[upper_rot].max() < 1e-3
    np.testing.assert_allclose(angles_deg(closed.pose_at(end), raw.pose_at(end))[legs_rot], 0.0, atol=1e-6)
    ang = closed.pose_at(end).joint_angle_rad - closed.pose_at(0.0).joint_angle_rad
    np.testing.assert_allclose(ang[[1, 3]], 0.0, atol=1e-6)  # elbows
    assert angles_deg(closed.frame_pose(0), raw.frame_pose(0)).max() < 1e-9
    np.testing.assert_allclose(closed.cycle_displacement, raw.cycle_displacement, atol=1e-12)
    with pytest.raises(ValueError, match="unknown joints"):
        load_clip("walk", close_loop=("tail",))


def test_sitting_down_keeps_the_feet_planted_and_moves_the_pelvis_back_onto_the_seat(sitter):
    tl = sitter.timeline
    spec = sitter.spec
    feet = np.isin(sitter.vertex_link, [sitter.link_names.index("right_ankle"), sitter.link_names.index("left_ankle")])
    times = np.linspace(tl.settled_s, tl.settled_s + spec.sit_duration_s, 16)
    feet_xy = np.array([sitter.vertices_at(t)[feet, :2].mean(axis=0) for t in times])
    pelvis_xy = np.array([sitter.position_at(t)[:2] for t in times])
    assert np.max(np.linalg.norm(feet_xy - feet_xy[0], axis=1)) < 0.03
    back = pelvis_xy[0] - pelvis_xy[-1]
    facing = np.array([math.cos(spec.final_heading_rad), math.sin(spec.final_heading_rad)])
    assert back @ facing > 0.3  # moved backwards, away from where it faces
    np.testing.assert_allclose(pelvis_xy[-1], spec.waypoints_m[-1], atol=1e-9)
    # the walk itself stopped in front of the seat, by the same distance
    np.testing.assert_allclose(sitter.position_at(tl.arrive_s)[:2], pelvis_xy[0], atol=1e-9)


def test_a_runner_has_flight_phases_but_never_sinks_into_the_floor():
    with Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0), (20.0, 0.0)), speed_m_s=3.0, clip="run")) as h:
        lows = np.array([h.vertices_at(t)[:, 2].min() for t in np.arange(1.0, 3.0, 0.02)])
        assert lows.min() > -0.015  # as deep as the blend tolerance, the recorded clip sinks 7 cm
        assert np.mean(lows < 0.01) > 0.3  # on the ground a good part of the time
        assert lows.max() > 0.05  # and airborne in between
        x = np.array([h.position_at(t)[0] for t in (1.0, 3.0)])
        assert x[1] - x[0] == pytest.approx(6.0, rel=1e-9)


def test_a_pickled_humanoid_is_rebuilt_from_its_spec(walker):
    import pickle

    with pickle.loads(pickle.dumps(walker)) as copy:
        assert copy.spec == walker.spec
        np.testing.assert_array_equal(copy.vertices_at(2.2), walker.vertices_at(2.2))


def test_playback_rate_is_path_speed_over_the_clips_own_speed():
    frames = np.array(json.loads(WALK.read_text())["Frames"])
    clip_speed = (frames[-1, 1] - frames[0, 1]) / frames[:-1, 0].sum()  # root advance along x per second
    with Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0), (5.0, 0.0)), speed_m_s=1.5, height_m=1.7)) as h:
        assert h.playback_rate == pytest.approx(1.5 / (h.scale * clip_speed), rel=1e-9)
    # a dance that stays in place plays at its own rate while carried along the path
    with Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0), (5.0, 0.0)), clip="dance_b")) as h:
        assert h.playback_rate == 1.0
