"""Motion-captured people: the pybullet DeepMimic humanoid walking a path, posed as a trimesh.

A :class:`PersonSpec` says who walks where; a :class:`Humanoid` turns it into
the posed body at any scene time. The body is pybullet's
``humanoid/humanoid.urdf`` (loaded at ``globalScaling=0.25``, the scale the
DeepMimic clips are recorded at), posed from a clip of
:mod:`simbench.mocap`, its collision shapes (spheres, capsules, boxes) turned
into trimesh primitives and scaled to the person's height.

Frames
------
*Model frame*: the clip's and URDF's own frame, Y up, x forward, z to the
person's right; root at the pelvis. *World frame*: the scene's, z up, metres.
A model point p maps to the world as

    x_world = s * Rz(heading) @ R_up @ p + (x_path, y_path, 0),

with R_up (x, y, z) -> (x, -z, y) (Y up to z up, forward stays +x, the
person's left becomes +y), s = height_m / H0 (H0 the standing height of the
model) and heading the angle of the facing direction from world +x,
anticlockwise about z.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys

import numpy as np
from scipy.spatial.transform import Rotation

from simbench.mocap import REVOLUTE_JOINTS, SPHERICAL_JOINTS, MotionClip, Pose, blend_poses, load_clip
from simbench.person_path import WALK_BLEND_S, PathTimeline, PersonSpec, smoothstep

__all__ = ["PersonSpec", "Humanoid", "PathTimeline"]

#: Scale the DeepMimic clips are recorded at (pybullet's DeepMimic environment loads the URDF so).
URDF_GLOBAL_SCALING = 0.25
#: How deep a foot may sink into the floor when blending poses [m] (the recorded walk's own
#: lowest points scatter by +-1.3 cm about the floor).
FOOT_SINK_M = 0.015
#: Joints whose mismatch between a clip's last and first frame is spread over the cycle
#: (the upper body; the legs stay as recorded so planted feet do not slide).
LOOP_CLOSED_JOINTS = ("chest", "neck", "right_shoulder", "right_elbow", "left_shoulder", "left_elbow")
#: A clip whose root advances at least this fast [model m/s] is locomotion: its cadence follows
#: the path speed; slower clips (dances, get-ups) play at their own rate while carried along.
LOCOMOTION_MIN_SPEED = 0.25
#: Bounds of the playback rate of a locomotion clip (outside them the feet slide).
PLAYBACK_RATE_RANGE = (0.25, 4.0)
#: Largest slope (sine) of the seated thighs; bounds the seat heights a person can sit on.
MAX_THIGH_SLOPE = 0.7
#: Forward lean of the chest half-way through sitting down [rad].
SIT_LEAN_RAD = 0.35
#: Seated arms: shoulder flexion and elbow flexion [rad] (hands towards the thighs).
SIT_SHOULDER_RAD = 0.35
SIT_ELBOW_RAD = 0.9
#: Tessellation of the primitives: icosphere subdivisions, capsule (around, along) counts.
SPHERE_SUBDIVISIONS = 2
SMALL_SPHERE_SUBDIVISIONS = 1
CAPSULE_COUNT = (14, 8)

_R_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # model (Y up) -> world (z up)


@contextlib.contextmanager
def _native_output_silenced():
    """Send what C code writes to file descriptors 1 and 2 to /dev/null for the duration."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = []
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no such descriptors (embedded interpreters): nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [devnull]:
            os.close(fd)


class Humanoid:
    """The posed body of one person at any scene time.

    Parameters
    ----------
    spec : PersonSpec

    Notes
    -----
    Each instance owns a pybullet DIRECT client holding the URDF, used as the
    kinematic chain: per call the pose goes in with
    ``resetBasePositionAndOrientation`` / ``resetJointStatesMultiDof`` and the
    link poses come out of ``getLinkStates``. The primitive meshes are built
    once in link-local coordinates; a call only transforms their vertices.

    Timeline: standing at the first waypoint until ``start_s``; walking (the
    clip, blended in and out over :data:`WALK_BLEND_S`, also around each pause
    of ``pauses_s``, standing still) until arrival; turning
    on the spot to the final heading; then, with ``sit_at_end``, sitting down
    over ``sit_duration_s`` and staying seated.

    Sitting: hips flex and knees bend together (shank vertical) from the
    standing pose to the seated one, eased with 3u^2 - 2u^3; the pelvis
    height follows from the legs so the soles stay on the floor, the pelvis
    moves back as the thighs swing forward so the feet stay planted, and the
    chest leans forward on the way down. Seated: thighs on the seat (pelvis
    at seat_height_m + thigh radius), shanks vertical, torso upright, hands
    towards the thighs. Chair for it: seat centre at the last waypoint, the
    backrest behind (against the final heading) at least the pelvis radius
    (0.06 height) away; the knees reach about 0.29 height in front.

    Walking: the clip's horizontal root motion is replaced by the path; its
    root height (the bobbing) is kept. The clip plays at the rate
    speed / (s * v_clip), v_clip the clip's own root speed over a cycle, so
    the feet keep their recorded ground speed at any path speed (bounded by
    :data:`PLAYBACK_RATE_RANGE`; clips slower than
    :data:`LOCOMOTION_MIN_SPEED` play at their own rate).

    References
    ----------
    Kahlmann, Remondino, Guillaume, "Range imaging technology: new
    developments and applications for people identification and tracking",
    section 4: the people walking (and sitting) in front of the SwissRanger
    whose boxes and 3D trajectories the tracker recovers. Peng et al.,
    DeepMimic (2018): the motion clips, as shipped with pybullet_data.
    """

    def __init__(self, spec: PersonSpec):
        with _native_output_silenced():  # pybullet announces its build time on import
            import pybullet
            import pybullet_data
            from pybullet_utils import bullet_client

        self.spec = spec
        self.clip: MotionClip = load_clip(spec.clip, close_loop=LOOP_CLOSED_JOINTS)
        with _native_output_silenced():  # the URDF parser warns on stdout about joints without <axis>
            self._pb = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
            self._pb.setAdditionalSearchPath(pybullet_data.getDataPath())
            self._body = self._pb.loadURDF(
                "humanoid/humanoid.urdf",
                [0.0, 0.0, 0.0],
                globalScaling=URDF_GLOBAL_SCALING,
                useFixedBase=True,
                flags=self._pb.URDF_MAINTAIN_LINK_ORDER,
            )
        try:
            n = self._pb.getNumJoints(self._body)
            names = {self._pb.getJointInfo(self._body, j)[1].decode(): j for j in range(n)}
            self._links = list(range(n))
            #: link names in pybullet link index order
            self.link_names: tuple[str, ...] = tuple(self._pb.getJointInfo(self._body, j)[12].decode() for j in range(n))
            self._joint_index = [names[nm] for nm, _ in SPHERICAL_JOINTS] + [names[nm] for nm, _ in REVOLUTE_JOINTS]
            self._build_meshes()

            # standing pose: all joints neutral, root upright, soles on the floor (model y = 0)
            zero = Pose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.tile([0.0, 0.0, 0.0, 1.0], (8, 1)), np.zeros(4))
            v = self._model_vertices(zero)
            self._stand_root_y = -float(v[:, 1].min())
            #: standing height of the unscaled model [model m]
            self.model_height = float(v[:, 1].max() - v[:, 1].min())
            #: scale from model to world (height_m / model height)
            self.scale = spec.height_m / self.model_height
            self._stand = zero.replace_root(position=np.array([0.0, self._stand_root_y, 0.0]))

            hip = names["right_hip"]
            knee = names["right_knee"]
            states = self._pb.getLinkStates(self._body, [hip, knee], computeForwardKinematics=1)
            self._thigh_length = float(np.linalg.norm(np.subtract(states[1][4], states[0][4])))
            hip_shapes = self._pb.getCollisionShapeData(self._body, hip)
            self._thigh_radius = float(hip_shapes[0][3][1])  # capsule (length, radius)

            self._foot_links = [names["right_ankle"], names["left_ankle"]]
            self._foot_vertices = np.flatnonzero(np.isin(self._vertex_link, self._foot_links))
            self._prepare_clip()
            self._seated = self._seated_pose()
            self._stand_feet_forward = self._feet_metrics(self._stand)[1]
            #: how far the pelvis moves back while sitting down, feet planted [m]
            self.sit_step_back_m = self.scale * (self._feet_metrics(self._seated)[1] - self._stand_feet_forward)
            self.timeline = PathTimeline(spec, self.sit_step_back_m if spec.sit_at_end else 0.0)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ construction
    def _build_meshes(self) -> None:
        import trimesh

        pb = self._pb
        verts, faces, owner = [], [], []
        count = 0
        for link in self._links:
            for shape in pb.getCollisionShapeData(self._body, link):
                geom, dims = shape[2], shape[3]
                if geom == pb.GEOM_SPHERE:
                    r = dims[0]
                    sub = SPHERE_SUBDIVISIONS if r > 0.06 else SMALL_SPHERE_SUBDIVISIONS
                    m = trimesh.creation.icosphere(subdivisions=sub, radius=r)
                elif geom == pb.GEOM_CAPSULE:
                    m = trimesh.creation.capsule(height=dims[0], radius=dims[1], count=list(CAPSULE_COUNT))
                elif geom == pb.GEOM_BOX:
                    m = trimesh.creation.box(extents=dims[:3])
                else:
                    raise ValueError(f"humanoid link {link}: unsupported collision geometry type {geom}")
                # collision local frame is given relative to the link's centre-of-mass frame
                R = Rotation.from_quat(shape[6]).as_matrix()
                v = np.asarray(m.vertices) @ R.T + np.asarray(shape[5])
                verts.append(v)
                faces.append(np.asarray(m.faces) + count)
                owner.append(np.full(len(v), link))
                count += len(v)
        self._local_vertices = np.vstack(verts)
        self.faces = np.vstack(faces).astype(np.int64)
        self._vertex_link = np.concatenate(owner)

    def _prepare_clip(self) -> None:
        clip = self.clip
        d = clip.cycle_displacement
        horizontal = math.hypot(d[0], d[2])
        progresses = horizontal / clip.duration_s >= LOCOMOTION_MIN_SPEED
        yaw = math.atan2(d[2], d[0]) if progresses else 0.0
        self._clip_yaw = Rotation.from_rotvec([0.0, yaw, 0.0])
        #: clip's forward root speed [model m/s] (0 for clips that stay in place)
        self.clip_speed = horizontal / clip.duration_s if progresses else 0.0
        #: clip playback rate: path speed over the clip's own (scaled) speed, bounded; 1 in place
        self.playback_rate = 1.0
        if progresses:
            rate = self.spec.speed_m_s / (self.scale * self.clip_speed)
            self.playback_rate = min(max(rate, PLAYBACK_RATE_RANGE[0]), PLAYBACK_RATE_RANGE[1])
        # floor: the median over frames of the lowest body point, root at its recorded height;
        # frames whose lowest point is below it are lifted onto it (interpolated between frames)
        lows = []
        for k in range(clip.num_frames):
            pose = self._clip_pose_model(clip.frame_pose(k), lift_y=0.0)
            lows.append(self._model_vertices(pose)[:, 1].min())
        self._clip_frame_low_y = np.asarray(lows)
        floor_y = float(np.median(lows))
        #: (N,) root height correction of each clip frame [model m]: -floor, plus the lift
        self._clip_frame_lift_y = np.maximum(floor_y - self._clip_frame_low_y, 0.0) - floor_y

    def _clip_pose_model(self, pose: Pose, lift_y: float) -> Pose:
        """Clip pose with horizontal root motion removed, heading along +x, root raised by lift_y."""
        q = (self._clip_yaw * Rotation.from_quat(pose.root_quat)).as_quat()
        return pose.replace_root(position=np.array([0.0, pose.root_position[1] + lift_y, 0.0]), quat=q)

    def _walk_pose(self, clip_time_s: float) -> Pose:
        """The clip's pose at a clip time, in place, soles on the floor (model frame)."""
        clip = self.clip
        t = clip_time_s % clip.duration_s if clip.loop == "wrap" else clip_time_s
        lift = float(np.interp(t, clip.frame_times_s, self._clip_frame_lift_y))
        return self._clip_pose_model(clip.pose_at(clip_time_s), lift)

    def _seated_pose(self) -> Pose:
        spec = self.spec
        root_y = (spec.seat_height_m + self.scale * self._thigh_radius) / self.scale
        shank = self._stand_root_y - self._thigh_length  # knee joint to sole [model m]
        # thighs rise (beta > 0) or fall so the shank stands vertical with the sole on the floor
        sin_beta = (shank - root_y) / self._thigh_length
        if spec.sit_at_end and abs(sin_beta) > MAX_THIGH_SLOPE:
            lo, hi = (self.scale * (shank + sign * MAX_THIGH_SLOPE * self._thigh_length - self._thigh_radius)
                      for sign in (-1.0, 1.0))
            raise ValueError(f"PersonSpec.seat_height_m {spec.seat_height_m:g} m is out of reach for a person of "
                             f"{spec.height_m:g} m (feet on the floor): needs {lo:.2f} to {hi:.2f} m")
        sin_beta = float(np.clip(sin_beta, -MAX_THIGH_SLOPE, MAX_THIGH_SLOPE))
        hip = 0.5 * math.pi + math.asin(sin_beta)
        q_hip = Rotation.from_rotvec([0.0, 0.0, hip]).as_quat()
        q_sh = Rotation.from_rotvec([0.0, 0.0, SIT_SHOULDER_RAD]).as_quat()
        joints = np.tile([0.0, 0.0, 0.0, 1.0], (8, 1))
        order = [nm for nm, _ in SPHERICAL_JOINTS]
        for nm in ("right_hip", "left_hip"):
            joints[order.index(nm)] = q_hip
        for nm in ("right_shoulder", "left_shoulder"):
            joints[order.index(nm)] = q_sh
        angles = np.zeros(4)
        rev = [nm for nm, _ in REVOLUTE_JOINTS]
        angles[rev.index("right_knee")] = angles[rev.index("left_knee")] = -hip
        angles[rev.index("right_elbow")] = angles[rev.index("left_elbow")] = SIT_ELBOW_RAD
        return Pose(np.array([0.0, root_y, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]), joints, angles)

    # ------------------------------------------------------------------ posing
    def _model_vertices(self, pose: Pose) -> np.ndarray:
        """All body vertices in the model frame for a pose, shape (V, 3) [model m]."""
        R, p = self._link_poses(pose)
        vl = self._vertex_link
        return np.einsum("nij,nj->ni", R[vl], self._local_vertices) + p[vl]

    def _link_poses(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """Centre-of-mass frames of all links in the model frame: R (L, 3, 3), p (L, 3)."""
        pb = self._pb
        pb.resetBasePositionAndOrientation(self._body, pose.root_position.tolist(), pose.root_quat.tolist())
        values = [q.tolist() for q in pose.joint_quat] + [[float(a)] for a in pose.joint_angle_rad]
        pb.resetJointStatesMultiDof(self._body, self._joint_index, values)
        states = pb.getLinkStates(self._body, self._links, computeForwardKinematics=1)
        p = np.array([s[0] for s in states])
        R = Rotation.from_quat([s[1] for s in states]).as_matrix()
        return R, p

    def _feet_metrics(self, pose: Pose) -> tuple[float, float]:
        """For a pose's joints (root at the origin, its orientation kept) [model m]: height of the
        root above the floor, and the mean forward (x) offset of the feet.

        The floor is under the sole of the standing foot (the foot whose centre is lower), but a
        toe pointing down behind may sink at most :data:`FOOT_SINK_M` before it lifts the body."""
        R, p = self._link_poses(pose.replace_root(position=np.zeros(3)))
        sel = self._foot_vertices
        vl = self._vertex_link[sel]
        xy = np.einsum("nkj,nj->nk", R[vl, :2, :], self._local_vertices[sel]) + p[vl, :2]
        stance = self._foot_links[int(np.argmin(p[self._foot_links, 1]))]
        clearance = max(-float(xy[vl == stance, 1].min()), -float(xy[:, 1].min()) - FOOT_SINK_M / self.scale)
        return clearance, float(xy[:, 0].mean())

    def _sole_clearance(self, pose: Pose) -> float:
        """Height of the root above the lowest foot point for a pose's joints [model m]."""
        return self._feet_metrics(pose)[0]

    def _state_at(self, time_s: float) -> tuple[Pose, float, np.ndarray]:
        """Model-frame pose, heading [rad] and path point (x, y) [m] at a scene time."""
        tl = self.timeline
        t = float(time_s)
        arc = tl.arc_at(t)
        xy = tl.point_at_arc(arc)
        heading = tl.heading_at(t)
        leg = tl.walking_at(t)
        if leg is not None:
            w = smoothstep(min(t - leg[0], leg[1] - t) / WALK_BLEND_S)
            walk = self._walk_pose(self.playback_rate * tl.walked_time_s(t))
            if w >= 1.0:
                return walk, heading, xy
            # blending stand <-> walk: pelvis height from the blended legs, so the soles stay on
            # the floor, plus the walk's own foot height faded in (continuous at both ends)
            pose = blend_poses(self._stand, walk, w)
            walk_low = walk.root_position[1] - self._sole_clearance(walk)
            root_y = self._sole_clearance(pose) + w * walk_low
            return pose.replace_root(position=np.array([0.0, root_y, 0.0])), heading, xy
        if not self.spec.sit_at_end or t <= tl.settled_s:
            return self._stand, heading, xy
        u_lin = (t - tl.settled_s) / self.spec.sit_duration_s
        u = smoothstep(u_lin)
        pose = blend_poses(self._stand, self._seated, u)
        # pelvis height and position from the legs' posture: soles on the floor, feet planted,
        # so the pelvis moves back and down onto the seat
        clearance, feet_forward = self._feet_metrics(pose)
        pose = pose.replace_root(position=np.array([0.0, clearance, 0.0]))
        back_m = self.scale * (feet_forward - self._stand_feet_forward)
        xy = xy - back_m * np.array([math.cos(heading), math.sin(heading)])
        if 0.0 < u_lin < 1.0:
            lean = Rotation.from_rotvec([0.0, 0.0, -SIT_LEAN_RAD * math.sin(math.pi * u_lin)])
            q = pose.joint_quat.copy()
            chest = [nm for nm, _ in SPHERICAL_JOINTS].index("chest")
            q[chest] = (Rotation.from_quat(q[chest]) * lean).as_quat()
            pose = Pose(pose.root_position, pose.root_quat, q, pose.joint_angle_rad)
        return pose, heading, xy

    def _world_affine(self, heading: float, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s = math.cos(heading), math.sin(heading)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return self.scale * (Rz @ _R_UP), np.array([xy[0], xy[1], 0.0])

    # ------------------------------------------------------------------ public
    @property
    def id(self) -> int:
        """Instance id of the person (``spec.id``)."""
        return self.spec.id

    @property
    def vertex_link(self) -> np.ndarray:
        """Link index (into :attr:`link_names`) of every vertex, shape (V,) int."""
        return self._vertex_link

    def face_body_parts(self) -> np.ndarray:
        """Body part of every face: 0 clothes, 1 skin (face, hands), 2 hair (top and back of the head).

        The head is the ``neck`` link's sphere (model frame: y up, x forward):
        hair where a face's centre lies above 0.3 of the radius or behind -0.4 of it
        (and not below -0.3); the rest of the head and the ``*_wrist`` links are skin.
        """
        link_of_face = self._vertex_link[self.faces[:, 0]]
        centre = self._local_vertices[self.faces].mean(axis=1)       # link frame [model m]
        out = np.zeros(len(self.faces), np.int64)
        head = link_of_face == self.link_names.index("neck")
        radius = float(np.max(np.abs(self._local_vertices[self._vertex_link == self.link_names.index("neck")])))
        hands = np.isin(link_of_face, [self.link_names.index(n) for n in ("left_wrist", "right_wrist")])
        out[head | hands] = 1
        behind = (centre[:, 0] < -0.4 * radius) & (centre[:, 1] > -0.3 * radius)
        hair = head & ((centre[:, 1] > 0.3 * radius) | behind)
        out[hair] = 2
        return out

    @property
    def num_vertices(self) -> int:
        """Number of vertices of the body mesh (the same at every time)."""
        return int(self._local_vertices.shape[0])

    def vertices_at(self, time_s: float) -> np.ndarray:
        """Vertices of the posed body in the world frame, shape (V, 3) [m].

        The faces are :attr:`faces` (constant), so a renderer may update only
        the vertex buffer each frame.
        """
        pose, heading, xy = self._state_at(time_s)
        R, p = self._link_poses(pose)
        A, b = self._world_affine(heading, xy)
        M = A @ R  # (L, 3, 3) link -> world rotation and scale
        t = p @ A.T + b  # (L, 3)
        vl = self._vertex_link
        return np.einsum("nij,nj->ni", M[vl], self._local_vertices) + t[vl]

    def mesh_at(self, time_s: float):
        """The posed body at a scene time as one trimesh in the world frame (z up) [m].

        Parameters
        ----------
        time_s : float
            Scene time [s].

        Returns
        -------
        trimesh.Trimesh
            Concatenation of the links' closed primitives (spheres, capsules,
            boxes), not boolean-unioned; faces are the same at every time.
        """
        import trimesh

        return trimesh.Trimesh(vertices=self.vertices_at(time_s), faces=self.faces, process=False)

    def position_at(self, time_s: float) -> np.ndarray:
        """Body centre (root / pelvis joint) in the world frame at a scene time, shape (3,) [m]."""
        pose, heading, xy = self._state_at(time_s)
        A, b = self._world_affine(heading, xy)
        return A @ pose.root_position + b

    def heading_at(self, time_s: float) -> float:
        """Facing direction [rad] from world +x, anticlockwise about z, in [-pi, pi)."""
        return self.timeline.heading_at(float(time_s))

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        pb = getattr(self, "_pb", None)
        if pb is not None:
            try:
                pb.disconnect()
            except Exception:  # already disconnected by pybullet itself
                pass
            self._pb = None

    def __reduce__(self):
        # the pybullet client cannot be pickled: a copy (e.g. for a worker process) is rebuilt from the spec
        return (Humanoid, (self.spec,))

    def __enter__(self) -> "Humanoid":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
