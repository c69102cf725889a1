"""Small rotation and interpolation helpers (quaternions are MuJoCo's (w, x, y, z))."""

from __future__ import annotations

import numpy as np

UP = np.array([0.0, 0.0, 1.0])


def unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise ValueError("cannot normalise a zero vector")
    return np.asarray(v, float) / n


def frame_matrix(x_axis: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose columns are x = ``x_axis``, z as close to ``z_hint`` as orthogonality allows."""
    x = unit(x_axis)
    z = np.asarray(z_hint, float) - np.dot(z_hint, x) * x
    if np.linalg.norm(z) < 1e-6:  # hint parallel to x: any perpendicular will do
        z = np.cross(x, [0.0, 1.0, 0.0] if abs(x[1]) < 0.9 else [1.0, 0.0, 0.0])
    z = unit(z)
    return np.stack([x, np.cross(z, x), z], axis=1)


def frame_from_z(z_axis: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose z column is exactly ``z_axis`` and whose x column is as close to ``x_hint``."""
    z = unit(z_axis)
    x = np.asarray(x_hint, float) - np.dot(x_hint, z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x = unit(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def mat_to_quat(r: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (4,) quaternion (w, x, y, z), w >= 0."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).ravel())
    return q if q[0] >= 0 else -q


def rotate_about(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` rotated by ``angle`` (rad) about unit ``axis`` (Rodrigues)."""
    a = unit(axis)
    c, s = np.cos(angle), np.sin(angle)
    return v * c + np.cross(a, v) * s + a * np.dot(a, v) * (1 - c)


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk time scaling of s in [0, 1] (zero velocity and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation between quaternions for weights ``w`` (N,) -> (N, 4)."""
    q0, q1 = unit(q0), unit(q1)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    w = np.asarray(w, float)[:, None]
    if d > 0.9995:
        out = q0 * (1 - w) + q1 * w
    else:
        theta = np.arccos(d)
        out = (np.sin((1 - w) * theta) * q0 + np.sin(w * theta) * q1) / np.sin(theta)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def lookat_xyaxes(pos: np.ndarray, target: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """MuJoCo camera ``xyaxes`` (6,) for a camera at ``pos`` looking at ``target`` with ``roll`` (rad)."""
    fwd = unit(np.asarray(target, float) - np.asarray(pos, float))
    right = unit(np.cross(fwd, UP))
    up = np.cross(right, fwd)
    right, up = right * np.cos(roll) + up * np.sin(roll), up * np.cos(roll) - right * np.sin(roll)
    return np.concatenate([right, up])
