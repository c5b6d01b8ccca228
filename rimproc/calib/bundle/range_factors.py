"""ToF range factor for the range-augmented bundle adjustment (a GTSAM ``CustomFactor``).

Each LED's decoded distance at its centroid is an observation of the distance
from the station's projection centre to the target, with an unknown range
offset ``o`` and scale ``s`` common to the whole network.
"""

from __future__ import annotations

import numpy as np

__all__ = ["range_error", "make_range_factor"]


def range_error(T_board_cam: np.ndarray, point_m: np.ndarray, offset_scale: np.ndarray, measured_m: float,
                want_jacobians: bool = False):
    """Residual of one range observation and its Jacobians.

    Parameters
    ----------
    T_board_cam : (4, 4) float
        Station pose (camera centre ``t = T[:3, 3]``, rotation ``R = T[:3, :3]``).
    point_m : (3,) float
        Target in the board frame [m].
    offset_scale : (2,) float
        Range offset o [m] and scale s [1].
    measured_m : float
        Decoded (radial) distance d [m].
    want_jacobians : bool
        Also return the Jacobians.

    Returns
    -------
    e : (1,) float
        ``e = (1 + s) * |X - t| + o - d`` [m].
    J_pose, J_point, J_os : (1, 6), (1, 3), (1, 2) float, when asked
        Derivatives with respect to the GTSAM Pose3 tangent ``[omega, v]``
        (right perturbation ``T Exp(xi)``: ``dt = R dv``), the point, and (o, s).

    Notes
    -----
    With ``rho = |X - t|`` and ``n = (X - t) / rho``:
    ``de/dX = (1 + s) n^T``, ``de/dv = -(1 + s) n^T R``, ``de/domega = 0``,
    ``de/do = 1``, ``de/ds = rho``.
    """
    R, t = T_board_cam[:3, :3], T_board_cam[:3, 3]
    o, s = float(offset_scale[0]), float(offset_scale[1])
    diff = np.asarray(point_m, float) - t
    rho = float(np.linalg.norm(diff))
    e = np.array([(1.0 + s) * rho + o - measured_m])
    if not want_jacobians:
        return e
    n = diff / rho
    J_pose = np.zeros((1, 6))
    J_pose[0, 3:] = -(1.0 + s) * (n @ R)
    J_point = ((1.0 + s) * n)[None, :]
    J_os = np.array([[1.0, rho]])
    return e, J_pose, J_point, J_os


def make_range_factor(noise, pose_key: int, point_key: int, os_key: int, measured_m: float):
    """A ``gtsam.CustomFactor`` wrapping :func:`range_error`.

    Parameters
    ----------
    noise : gtsam.noiseModel.Base
        1-D noise model of the range [m].
    pose_key, point_key, os_key : int
        Keys of the Pose3, Point3 and Vector2 (offset, scale).
    measured_m : float
        Measured distance [m].
    """
    import gtsam

    def error(this, values, jacobians):
        pose = values.atPose3(this.keys()[0])
        point = values.atPoint3(this.keys()[1])
        os_ = values.atVector(this.keys()[2])
        if jacobians is None:
            return range_error(pose.matrix(), point, os_, measured_m)
        e, jp, jx, jo = range_error(pose.matrix(), point, os_, measured_m, want_jacobians=True)
        jacobians[0] = jp
        jacobians[1] = jx
        jacobians[2] = jo
        return e

    return gtsam.CustomFactor(noise, [pose_key, point_key, os_key], error)
