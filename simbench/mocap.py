"""DeepMimic motion-capture clips: loading, frame layout and slerp interpolation.

A clip (``pybullet_data/data/motions/humanoid3d_<name>.txt``) is JSON with a
``"Frames"`` list; each frame holds 44 numbers (the layout of pybullet's
``HumanoidPoseInterpolator``)::

    [0]      duration of the frame (time to the next one) [s]
    [1:4]    root position (x, y, z), Y up, model units [m at globalScaling 0.25]
    [4:8]    root orientation quaternion (w, x, y, z)
    then, in this order, one quaternion (w, x, y, z) per spherical joint and
    one angle [rad] per revolute joint:
    chest, neck, right_hip, right_knee*, right_ankle, right_shoulder,
    right_elbow*, left_hip, left_knee*, left_ankle, left_shoulder, left_elbow*
    (* revolute)

Everything here works in the clip's own *model frame* (Y up, x forward, z to
the person's right); :mod:`simbench.humans` maps it into the z-up world.
Quaternions are stored scalar-last (x, y, z, w) like pybullet and scipy.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "SPHERICAL_JOINTS",
    "REVOLUTE_JOINTS",
    "FRAME_LENGTH",
    "Pose",
    "MotionClip",
    "blend_poses",
    "clip_path",
    "load_clip",
]

#: Spherical joints in the order this module stores them, with the index of the
#: first of their four (w, x, y, z) numbers in a clip frame.
SPHERICAL_JOINTS: tuple[tuple[str, int], ...] = (
    ("chest", 8),
    ("neck", 12),
    ("right_hip", 16),
    ("right_ankle", 21),
    ("right_shoulder", 25),
    ("left_hip", 30),
    ("left_ankle", 35),
    ("left_shoulder", 39),
)
#: Revolute joints (one angle [rad] each) and their index in a clip frame.
REVOLUTE_JOINTS: tuple[tuple[str, int], ...] = (
    ("right_knee", 20),
    ("right_elbow", 29),
    ("left_knee", 34),
    ("left_elbow", 43),
)
#: Numbers in one clip frame.
FRAME_LENGTH = 44


@dataclass(frozen=True)
class Pose:
    """One posture of the DeepMimic humanoid in the model frame (Y up).

    Attributes
    ----------
    root_position : (3,) float
        Root (pelvis) position [model m].
    root_quat : (4,) float
        Root orientation, (x, y, z, w).
    joint_quat : (8, 4) float
        Spherical joint rotations (x, y, z, w), order of :data:`SPHERICAL_JOINTS`.
    joint_angle_rad : (4,) float
        Revolute joint angles [rad], order of :data:`REVOLUTE_JOINTS`.
    """

    root_position: np.ndarray
    root_quat: np.ndarray
    joint_quat: np.ndarray
    joint_angle_rad: np.ndarray

    def replace_root(self, position: np.ndarray | None = None, quat: np.ndarray | None = None) -> "Pose":
        """Return a copy with the root position and/or orientation replaced."""
        return Pose(
            self.root_position if position is None else np.asarray(position, dtype=float),
            self.root_quat if quat is None else np.asarray(quat, dtype=float),
            self.joint_quat,
            self.joint_angle_rad,
        )


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def _frame_rotations(frames: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of the root and the spherical joints.

    Parameters
    ----------
    frames : (N, 44) float

    Returns
    -------
    (N, 9, 4) float
        Index 0 is the root, then :data:`SPHERICAL_JOINTS` in order; normalised.
    """
    starts = [4] + [i for _, i in SPHERICAL_JOINTS]
    q_wxyz = np.stack([frames[:, i : i + 4] for i in starts], axis=1)
    q = _wxyz_to_xyzw(q_wxyz)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def blend_poses(a: Pose, b: Pose, weight: float) -> Pose:
    """Interpolate two poses: slerp for rotations, linear for positions and angles.

    Parameters
    ----------
    a, b : Pose
    weight : float
        0 gives ``a``, 1 gives ``b``.

    Notes
    -----
    Slerp of rotations q_a, q_b at weight w is q_a * exp(w * log(q_a^-1 q_b)),
    the geodesic on SO(3); computed for all joints at once with scipy.
    """
    w = float(weight)
    if w <= 0.0:
        return a
    if w >= 1.0:
        return b
    qa = np.vstack([a.root_quat[None], a.joint_quat])
    qb = np.vstack([b.root_quat[None], b.joint_quat])
    ra = Rotation.from_quat(qa)
    rel = (ra.inv() * Rotation.from_quat(qb)).as_rotvec()
    q = (ra * Rotation.from_rotvec(w * rel)).as_quat()
    return Pose(
        (1.0 - w) * a.root_position + w * b.root_position,
        q[0],
        q[1:],
        (1.0 - w) * a.joint_angle_rad + w * b.joint_angle_rad,
    )


class MotionClip:
    """A DeepMimic clip with interpolation at any clip time.

    Parameters
    ----------
    frames : (N, 44) array_like
        The clip's ``"Frames"`` rows.
    loop : str
        ``"wrap"`` (cyclic: time is taken modulo the cycle, and the root's
        progression over a cycle accumulates) or ``"none"`` (held at the ends).
    name : str
        Label for messages.
    close_loop : sequence of str
        For a wrapping clip, the joints (names of :data:`SPHERICAL_JOINTS` and
        :data:`REVOLUTE_JOINTS`, or ``"root"`` for the root orientation and
        height) whose mismatch between the last frame and the first is spread
        over the cycle so playback does not jump at the wrap (see Notes).
        Empty by default: the frames are returned as recorded.

    Notes
    -----
    Frame k starts at t_k = sum_{i<k} duration_i. Between frames k and k+1 at
    fraction f = (t - t_k) / duration_k, rotations are slerped
    (q_k * exp(f * log(q_k^-1 q_{k+1}))) and positions and revolute angles are
    interpolated linearly, as pybullet's ``HumanoidPoseInterpolator.Slerp``
    does. In a wrapping clip the last frame is the first pose of the next
    cycle, so a cycle lasts t_{N-1} = T.

    Loop closure: the recorded last frame differs from the first (the walk's
    right shoulder by 28 deg). For each joint named in ``close_loop`` its
    rotation becomes q'_k = q_k * exp((t_k / T) * log(q_{N-1}^-1 q_0)) (an
    angle, or for ``"root"`` also the root height and lateral offset,
    x'_k = x_k + (t_k / T) (x_0 - x_{N-1})), so frame 0 is unchanged and
    frame N-1 equals frame 0 (plus the progression). Spreading the legs'
    mismatch would make planted feet slide, so a walker closes only its
    upper body.
    """

    def __init__(self, frames, loop: str = "wrap", name: str = "clip", close_loop: tuple[str, ...] = ()):
        frames = np.asarray(frames, dtype=float)
        if frames.ndim != 2 or frames.shape[1] != FRAME_LENGTH or frames.shape[0] < 2:
            raise ValueError(f"{name}: expected at least 2 frames of {FRAME_LENGTH} numbers, got shape {frames.shape}")
        if loop not in ("wrap", "none"):
            raise ValueError(f"{name}: unknown Loop mode {loop!r} (expected 'wrap' or 'none')")
        durations_s = frames[:-1, 0]
        if np.any(durations_s <= 0):
            raise ValueError(f"{name}: frame durations must be positive")
        self.name = name
        self.loop = loop
        self.frames = frames
        #: (N,) start time of each frame [s]
        self.frame_times_s = np.concatenate([[0.0], np.cumsum(durations_s)])
        #: clip length = duration of one cycle [s]
        self.duration_s = float(self.frame_times_s[-1])
        #: (3,) root displacement over one cycle [model m]
        self.cycle_displacement = frames[-1, 1:4] - frames[0, 1:4]
        n = frames.shape[0]
        rot = Rotation.from_quat(_frame_rotations(frames).reshape(-1, 4))
        self._root_position = frames[:, 1:4].copy()
        self._angles = frames[:, [i for _, i in REVOLUTE_JOINTS]].copy()
        rot_names = ["root"] + [nm for nm, _ in SPHERICAL_JOINTS]
        ang_names = [nm for nm, _ in REVOLUTE_JOINTS]
        unknown = set(close_loop) - set(rot_names) - set(ang_names)
        if unknown:
            raise ValueError(f"{name}: close_loop names unknown joints {sorted(unknown)}")
        #: joints whose loop mismatch is spread over the cycle
        self.closed_joints = tuple(close_loop) if loop == "wrap" else ()
        if self.closed_joints:
            w = self.frame_times_s / self.duration_s  # (N,) 0 at the first frame, 1 at the last
            first, last = rot[0:9], rot[(n - 1) * 9 : n * 9]
            rot_mask = np.array([nm in self.closed_joints for nm in rot_names], dtype=float)
            closure = (last.inv() * first).as_rotvec() * rot_mask[:, None]  # (9, 3)
            rot = rot * Rotation.from_rotvec((w[:, None, None] * closure[None]).reshape(-1, 3))
            ang_mask = np.array([nm in self.closed_joints for nm in ang_names], dtype=float)
            self._angles += w[:, None] * (self._angles[0] - self._angles[-1]) * ang_mask
            if "root" in self.closed_joints:
                self._root_position[:, 1:] += w[:, None] * (self._root_position[0, 1:] - self._root_position[-1, 1:])
                self.cycle_displacement = self._root_position[-1] - self._root_position[0]
        self._rot = rot
        # relative rotation from frame k to frame k+1, as rotation vectors (N-1, 9, 3)
        idx = np.arange((n - 1) * 9)
        self._rel_rotvec = (rot[idx].inv() * rot[idx + 9]).as_rotvec().reshape(n - 1, 9, 3)

    @property
    def num_frames(self) -> int:
        """Number of frames in the file."""
        return int(self.frames.shape[0])

    def frame_pose(self, k: int) -> Pose:
        """The pose of frame ``k`` (quaternions normalised; loop-closed if asked for)."""
        q = self._rot[k * 9 : (k + 1) * 9].as_quat()
        return Pose(self._root_position[k].copy(), q[0], q[1:], self._angles[k].copy())

    def pose_at(self, clip_time_s: float) -> Pose:
        """Interpolated pose at a clip time.

        Parameters
        ----------
        clip_time_s : float
            Time in the clip [s]; for a wrapping clip any value (it cycles, the
            root keeps progressing by :attr:`cycle_displacement` each cycle).

        Returns
        -------
        Pose
            In the model frame, root position including the clip's progression.
        """
        t = float(clip_time_s)
        cycles = 0.0
        if self.loop == "wrap":
            cycles = np.floor(t / self.duration_s)
            t = t - cycles * self.duration_s
        t = min(max(t, 0.0), self.duration_s)
        k = int(np.searchsorted(self.frame_times_s, t, side="right") - 1)
        k = min(max(k, 0), self.num_frames - 2)
        f = (t - self.frame_times_s[k]) / (self.frame_times_s[k + 1] - self.frame_times_s[k])
        r0 = self._rot[k * 9 : (k + 1) * 9]
        if f == 0.0:
            q = r0.as_quat()
        else:
            q = (r0 * Rotation.from_rotvec(f * self._rel_rotvec[k])).as_quat()
        p0, p1 = self._root_position[k], self._root_position[k + 1]
        a0, a1 = self._angles[k], self._angles[k + 1]
        root = p0 + f * (p1 - p0) + cycles * self.cycle_displacement
        return Pose(root, q[0], q[1:], a0 + f * (a1 - a0))


def clip_path(name: str) -> Path:
    """Path of the DeepMimic clip ``humanoid3d_<name>.txt`` shipped with pybullet_data."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "data" / "motions" / f"humanoid3d_{name}.txt"


def load_clip(name_or_path: str | Path, close_loop: tuple[str, ...] = ()) -> MotionClip:
    """Load a DeepMimic clip by name (``"walk"``, ``"run"``, ...) or by file path.

    ``close_loop`` is passed to :class:`MotionClip`.

    Raises
    ------
    ValueError
        If the file does not exist or is not a DeepMimic clip.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = clip_path(str(name_or_path))
    if not path.is_file():
        raise ValueError(f"{path}: no such motion clip")
    try:
        data = json.loads(path.read_text())
        frames = data["Frames"]
        loop = str(data.get("Loop", "wrap"))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a DeepMimic motion clip ({exc.__class__.__name__})") from None
    return MotionClip(frames, loop=loop, name=str(path), close_loop=close_loop)
