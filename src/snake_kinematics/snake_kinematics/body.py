"""Body shape of the snake: the chain of crosses for any joint vector θ (no rclpy).

Conventions (docs/design.md#conventions, top view, x-y plane, angles counter-clockwise, REP 103):

- Each link is a rigid cross: a centre member of length 2l along the chain and a transverse
  member of half-length w (w = l for the paper's symmetric crosses, so a scale tip is
  r = √2·l from either joint of its link, at 45° to the link's axis).
- Link i has centre c_i and heading ψ_i; its axis u_i = (cos ψ_i, sin ψ_i) points towards the
  head (link 1), which is the direction of low scale friction ("forward").
- Joint i joins the rear end of link i to the front end of link i+1:
  J_i = c_i − l·u_i = c_{i+1} + l·u_{i+1}, and ψ_{i+1} = ψ_i + θ_i.
- Scale tips of link i: left = c_i + w·n_i, right = c_i − w·n_i, n_i = (−sin ψ_i, cos ψ_i).
- By default link 1's centre is at the origin with heading 0; any pose can be given instead.

Every function takes a leading batch shape: θ of shape (..., n) gives poses of shape
(..., n + 1, 3), so many bodies are computed in one numpy call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from snake_kinematics.errors import GeometryError

LEFT = 0
RIGHT = 1
SIDE_NAMES = ('left', 'right')

# Default link half-length (m): a tabletop prototype with 10 cm crosses, the scale of the
# paper's hobby-servo robot. Every result is also reported in units of l.
DEFAULT_HALF_LENGTH_M = 0.05


@dataclass(frozen=True)
class CrossGeometry:
    """Geometry of one cross: centre half-length l and transverse half-length w (m)."""

    l: float = DEFAULT_HALF_LENGTH_M
    w: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.l) and self.l > 0.0):
            raise GeometryError(f'link half-length l = {self.l!r}; expected a finite length > 0 m')
        if self.w is not None and not (math.isfinite(self.w) and self.w > 0.0):
            raise GeometryError(
                f'transverse half-length w = {self.w!r}; expected a finite length > 0 m or None')

    @property
    def half_width(self) -> float:
        """Transverse half-length w (m); equals l unless given."""
        return self.l if self.w is None else float(self.w)

    @property
    def r(self) -> float:
        """Distance from a scale tip to either joint of its link (m), the four-bar's crank."""
        return math.hypot(self.l, self.half_width)

    @property
    def link_spacing(self) -> float:
        """Distance between the centres of neighbouring links in a straight chain (m)."""
        return 2.0 * self.l


def _as_theta(theta: Sequence[float] | np.ndarray) -> np.ndarray:
    arr = np.asarray(theta, dtype=float)
    if arr.ndim == 0:
        raise GeometryError(f'joint vector θ = {theta!r}; expected a sequence of angles in rad')
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f'joint vector θ = {arr.tolist()!r} has non-finite angles; expected rad')
    return arr


def headings(theta: Sequence[float] | np.ndarray, yaw0: float | np.ndarray = 0.0) -> np.ndarray:
    """Heading ψ_i of every link (rad), shape (..., n + 1), from θ (..., n) and link 1's yaw."""
    th = _as_theta(theta)
    yaw0 = np.asarray(yaw0, dtype=float)
    zeros = np.zeros(th.shape[:-1] + (1,))
    rel = np.concatenate([zeros, np.cumsum(th, axis=-1)], axis=-1)
    out: np.ndarray = rel + yaw0[..., None]
    return out


def link_poses(theta: Sequence[float] | np.ndarray, l: float = DEFAULT_HALF_LENGTH_M,
               origin: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Centre pose (x m, y m, yaw rad) of every link, shape (..., n + 1, 3); link 1 at ``origin``."""
    if not (math.isfinite(l) and l > 0.0):
        raise GeometryError(f'link half-length l = {l!r}; expected a finite length > 0 m')
    org = np.asarray(origin, dtype=float)
    if org.shape[-1:] != (3,):
        raise GeometryError(f'origin {origin!r}; expected (x m, y m, yaw rad)')
    th = _as_theta(theta)
    if th.ndim == 1 and org.ndim == 1 and th.size <= _LOOP_MAX_JOINTS:
        return _link_poses_loop(th.tolist(), l, float(org[0]), float(org[1]), float(org[2]))
    psi = headings(th, org[..., 2])
    u = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    # c_{k} = c_1 − l·Σ_{j<k} (u_j + u_{j+1}): every joint adds a half link on each side.
    steps = u[..., :-1, :] + u[..., 1:, :]
    offsets = np.concatenate([np.zeros(steps.shape[:-2] + (1, 2)), np.cumsum(steps, axis=-2)],
                             axis=-2)
    centres = org[..., None, :2] - l * offsets
    return np.concatenate([centres, psi[..., None]], axis=-1)


# One body at a time, numpy's per-call overhead outweighs its speed for chains this short
# (measured with scripts/benchmark.py), so a plain loop builds them.
_LOOP_MAX_JOINTS = 200


def _link_poses_loop(theta: list[float], l: float, x: float, y: float, yaw: float) -> np.ndarray:
    return np.array(link_pose_floats(theta, l, x, y, yaw))


def link_pose_floats(theta: Sequence[float], l: float, x: float = 0.0, y: float = 0.0,
                     yaw: float = 0.0) -> list[tuple[float, float, float]]:
    """Centre pose (x m, y m, yaw rad) of every link as floats, for one θ (rad); link 1 at (x, y, yaw).

    The same loop as link_poses for one body, unchecked: for callers that work in floats
    (the world model's steps) and have checked θ and l.
    """
    out = [(x, y, yaw)]
    cos, sin = math.cos, math.sin
    for t in theta:
        x -= l * cos(yaw)
        y -= l * sin(yaw)
        yaw += t
        x -= l * cos(yaw)
        y -= l * sin(yaw)
        out.append((x, y, yaw))
    return out


def joint_points(poses: np.ndarray, l: float = DEFAULT_HALF_LENGTH_M) -> np.ndarray:
    """Position (m) of every joint, shape (..., n, 2): joint i at the rear end of link i."""
    poses = np.asarray(poses, dtype=float)
    psi = poses[..., :-1, 2]
    return poses[..., :-1, :2] - l * np.stack([np.cos(psi), np.sin(psi)], axis=-1)


def scale_tips(poses: np.ndarray, w: float = DEFAULT_HALF_LENGTH_M) -> np.ndarray:
    """Both transverse tips (m) of every link, shape (..., n + 1, 2, 2): [link, LEFT/RIGHT, xy]."""
    poses = np.asarray(poses, dtype=float)
    psi = poses[..., 2]
    normal = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
    centre = poses[..., :2]
    return np.stack([centre + w * normal, centre - w * normal], axis=-2)


def member_ends(poses: np.ndarray, l: float = DEFAULT_HALF_LENGTH_M) -> np.ndarray:
    """Front and rear end (m) of every link's centre member, shape (..., n + 1, 2, 2)."""
    poses = np.asarray(poses, dtype=float)
    psi = poses[..., 2]
    axis = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    centre = poses[..., :2]
    return np.stack([centre + l * axis, centre - l * axis], axis=-2)


def outline_points(poses: np.ndarray, geometry: CrossGeometry = CrossGeometry()) -> np.ndarray:
    """Every extremity of every cross (m): member ends then transverse tips, shape (..., 4·(n+1), 2).

    The body outline is the union of the crosses' members, so its distance to a straight or
    gently curved wall is smallest at one of these points.
    """
    poses = np.asarray(poses, dtype=float)
    pts = np.concatenate([member_ends(poses, geometry.l), scale_tips(poses, geometry.half_width)],
                         axis=-2)
    return pts.reshape(pts.shape[:-3] + (-1, 2))


@dataclass(frozen=True)
class BodyShape:
    """The chain for one θ: link poses (n+1, 3), joints (n, 2) and scale tips (n+1, 2, 2), in m/rad."""

    poses: np.ndarray
    joints: np.ndarray
    tips: np.ndarray


def body_shape(theta: Sequence[float] | np.ndarray, geometry: CrossGeometry = CrossGeometry(),
               origin: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> BodyShape:
    """The whole chain of crosses for θ (rad), link 1's centre pose at ``origin``."""
    poses = link_poses(theta, geometry.l, origin)
    return BodyShape(poses=poses, joints=joint_points(poses, geometry.l),
                     tips=scale_tips(poses, geometry.half_width))


def compose(pose: Sequence[float] | np.ndarray, local: np.ndarray) -> np.ndarray:
    """Poses ``local`` (..., 3) expressed in the frame ``pose`` (x, y, yaw), returned in the parent frame."""
    pose = np.asarray(pose, dtype=float)
    local = np.asarray(local, dtype=float)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    x = pose[..., 0, None] + c[..., None] * local[..., 0] - s[..., None] * local[..., 1]
    y = pose[..., 1, None] + s[..., None] * local[..., 0] + c[..., None] * local[..., 1]
    return np.stack([x, y, local[..., 2] + pose[..., 2, None]], axis=-1)


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Angle (rad) wrapped to [−π, π)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi
