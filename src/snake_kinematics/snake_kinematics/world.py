"""World motion of the body: the shape stepped quasi-statically over directional friction (no rclpy).

At each small change of shape θ the body moves by the rigid motion that minimises the
friction dissipation (friction.py: the model and its cost; step_solver.py: the minimum).
In the limit of high grip (μ_backward, μ_lateral ≫ μ_forward) the tips that would move
backwards stick and the body moves as the fixed-pivot four-bars of fourbar.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from snake_kinematics import body
from snake_kinematics.errors import GeometryError
from snake_kinematics.friction import Contacts, Friction
from snake_kinematics.step_solver import RigidMotion, solve_rigid_motion

# A scale tip grips when its slip in a step is below this fraction of the step's largest
# deformation displacement.
GRIP_FRACTION = 0.02
# Spacing of the recorded body path, in units of l.
PATH_SPACING = 0.2
# A joint vector θ (rad): a sequence or a 1-D array.
Angles = Sequence[float] | np.ndarray


@dataclass
class WorldState:
    """Where the body is: θ (rad), link poses in odom (n+1, 3), scale tips (n+1, 2, 2), which tips grip.

    ``path`` (k, 2) holds the centroid (x, y) in m every PATH_SPACING·l of travel, oldest
    first, at most path_length points.
    """

    theta: np.ndarray
    poses: np.ndarray
    tips: np.ndarray
    gripping: np.ndarray
    steps: int = 0
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))



class WorldModel:
    """The body's pose in odom, advanced quasi-statically as θ changes."""

    def __init__(self, joint_count: int = 4, geometry: body.CrossGeometry = body.CrossGeometry(),
                 friction: Friction = Friction(), max_step_rad: float = math.radians(0.5),
                 max_steps_per_update: int = 400, path_length: int = 2000) -> None:
        if joint_count < 1:
            raise GeometryError(f'joint_count = {joint_count}; expected at least 1')
        if path_length < 2:
            raise GeometryError(f'path_length = {path_length}; expected at least 2 points')
        if not (math.isfinite(max_step_rad) and max_step_rad > 0.0):
            raise GeometryError(f'max_step_rad = {max_step_rad!r}; expected a finite angle > 0 rad')
        self.joint_count = joint_count
        self.geometry = geometry
        self.friction = friction
        self.max_step_rad = max_step_rad
        self.max_steps_per_update = max_steps_per_update
        self.path_length = path_length
        self._contacts = Contacts(joint_count + 1, friction)
        self.state: WorldState | None = None
        self._last: RigidMotion | None = None
        # The state's θ and link 1's pose as floats: the steps work in floats (see _step).
        self._solved: list[float] = []
        self._origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
        # The solved shape with link 1 at the origin (θ, contacts), reused by the next step.
        self._local_cache: tuple[list[float], list[tuple[float, float]]] | None = None

    @property
    def current(self) -> WorldState:
        """The state; GeometryError before the first reset or update places the body."""
        if self.state is None:
            raise GeometryError('the world model has no state yet; expected reset() or update() first')
        return self.state

    def set_friction(self, friction: Friction) -> None:
        """Change the friction coefficients from the next step on."""
        self.friction = friction
        self._contacts = Contacts(self.joint_count + 1, friction)

    def _local(self, theta: list[float]) -> tuple[list[tuple[float, float, float]], list[tuple[float, float]]]:
        """Link poses and the contacts (both tips of each link, left first) for θ with link 1 at the origin, as floats."""
        poses = body.link_pose_floats(theta, self.geometry.l)
        w = self.geometry.half_width
        tips = []
        for x, y, yaw in poses:
            nx, ny = -w * math.sin(yaw), w * math.cos(yaw)
            tips += [(x + nx, y + ny), (x - nx, y - ny)]
        return poses, tips

    def reset(self, theta: Angles, pose: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> WorldState:
        """Place the body with shape θ (rad) and link 1 at ``pose`` (x m, y m, yaw rad); nothing grips yet."""
        arr = self._check(theta)
        poses = body.link_poses(arr, self.geometry.l, pose)
        state = WorldState(theta=arr, poses=poses, tips=body.scale_tips(poses, self.geometry.half_width),
                           gripping=np.zeros((self.joint_count + 1, 2), dtype=bool),
                           path=poses[:, :2].mean(axis=0)[None, :])
        self.state = state
        self._solved = arr.tolist()
        self._origin = tuple(poses[0].tolist())
        self._last = None
        self._local_cache = None
        return state

    def preview(self, theta: Angles) -> np.ndarray:
        """Link poses (n+1, 3) for shape θ (rad) with link 1 where the last solved step left it."""
        return self._preview(self._check(theta).tolist())

    def _preview(self, values: list[float]) -> np.ndarray:
        x, y, yaw = self._origin if self.state is not None else (0.0, 0.0, 0.0)
        return np.array(body.link_pose_floats(values, self.geometry.l, x, y, yaw))

    def track(self, theta: Angles) -> np.ndarray:
        """Link poses (n+1, 3) for the measured shape θ (rad), solving world motion once θ has moved max_step_rad.

        The node's rule for a stream of joint vectors: the first places the body, later ones
        run the solve only when some joint has moved ``max_step_rad`` since the last solve
        (the change walked in steps of about that size), else the shape is drawn with link 1
        where the last solve left it. Fed every message or only the newest of a burst, the
        body ends up in nearly the same place (tested), so a caller may coalesce.
        """
        arr = self._check(theta)
        values = arr.tolist()
        if self.state is None:
            self.reset(arr)
            return self._preview(values)
        pending = self._pending(values)
        if pending >= self.max_step_rad:
            # Solve whole steps of exactly max_step_rad towards θ and leave the remainder
            # pending: the solved steps then do not depend on how far apart the messages
            # are, so processing only the newest of a burst changes nothing but rounding.
            whole = math.floor(pending / self.max_step_rad) * self.max_step_rad
            share = whole / pending
            self._walk(self.state, [b + (a - b) * share for a, b in zip(values, self._solved)])
        return self._preview(values)

    def pending(self, theta: Angles) -> float:
        """Largest joint change (rad) between θ and the last solved shape (inf before the first)."""
        return self._pending(self._check(theta).tolist())

    def _pending(self, values: list[float]) -> float:
        if self.state is None:
            return math.inf
        return max(abs(a - b) for a, b in zip(values, self._solved))

    def _check(self, theta: Angles) -> np.ndarray:
        arr = np.asarray(theta, dtype=float)
        if arr.shape != (self.joint_count,):
            raise GeometryError(f'joint vector of shape {arr.shape}; expected {self.joint_count} angles in rad')
        if not all(map(math.isfinite, arr.tolist())):
            raise GeometryError(
                f'joint vector {arr.tolist()!r}; expected {self.joint_count} finite angles in rad')
        return arr

    def update(self, theta: Angles) -> WorldState:
        """Move to shape θ (rad): split the change into steps of about max_step_rad and solve each."""
        arr = self._check(theta)
        if self.state is None:
            return self.reset(arr)
        return self._walk(self.state, arr.tolist())

    def _walk(self, st: WorldState, target: list[float]) -> WorldState:
        """Solve the steps from the solved θ to ``target`` (rad, floats); the state's θ is the last one solved."""
        done = self._solved
        largest = max(abs(a - b) for a, b in zip(target, done))
        if largest == 0.0:
            return st
        # Steps of about max_step_rad (rounded, so at most 1.5× it): a change just over one
        # step is one solve, not two half steps.
        steps = max(1, int(round(largest / self.max_step_rad)))
        steps = min(steps, self.max_steps_per_update)
        try:
            for k in range(1, steps + 1):
                left = steps - k + 1
                step_to = [b + (a - b) / left for a, b in zip(target, done)]
                self._step(st, done, step_to)
                done = step_to
            done = target
        finally:
            self._solved = done
            st.theta = np.array(done)
        return st

    def _step(self, st: WorldState, theta_old: list[float], theta_new: list[float]) -> None:
        # Plain floats: for a body of a few links numpy's per-call overhead was about as
        # much as the solve itself (measured with scripts/benchmark.py), and more again on a
        # node's first call after it slept.
        x0, y0, yaw = self._origin
        cy, sy = math.cos(yaw), math.sin(yaw)
        cache = self._local_cache
        if cache is not None and cache[0] == theta_old:
            old_local = cache[1]
        else:
            old_local = self._local(theta_old)[1]
        local_poses, new_local = self._local(theta_new)
        self._local_cache = (theta_new, new_local)
        old_world = [(x0 + cy * x - sy * y, y0 + sy * x + cy * y) for x, y in old_local]
        new_world = [(x0 + cy * x - sy * y, y0 + sy * x + cy * y) for x, y in new_local]   # link 1 held still
        count = len(new_world)
        centre = (math.fsum(p[0] for p in new_world) / count, math.fsum(p[1] for p in new_world) / count)
        scale = max(math.hypot(n[0] - o[0], n[1] - o[1]) for n, o in zip(new_world, old_world))
        if scale <= 0.0:
            return
        axes = []
        for pose in local_poses:
            heading = pose[2] + yaw
            axes += [(math.cos(heading), math.sin(heading))] * 2
        relative = [(x - centre[0], y - centre[1]) for x, y in new_world]
        motion = solve_rigid_motion(relative, centre, old_world, axes, self._contacts, scale, self._last)
        self._last = motion
        tx, ty, psi = motion.q.tolist()
        # The whole shape moves rigidly by q about the centre: poses and tips in one transform.
        c, s = math.cos(psi), math.sin(psi)
        ox, oy = x0 - centre[0], y0 - centre[1]
        px, py = centre[0] + tx + c * ox - s * oy, centre[1] + ty + s * ox + c * oy
        pyaw = (yaw + psi + math.pi) % math.tau - math.pi   # body.wrap_angle, for one float
        cp, sp = math.cos(pyaw), math.sin(pyaw)
        poses = [(px + cp * x - sp * y, py + sp * x + cp * y, h + pyaw) for x, y, h in local_poses]
        moved = [(centre[0] + tx + c * x - s * y, centre[1] + ty + s * x + c * y) for x, y in relative]
        limit = GRIP_FRACTION * scale
        grip = [scaled and math.hypot(m[0] - o[0], m[1] - o[1]) < limit
                for m, o, scaled in zip(moved, old_world, self._contacts.scaled_list)]
        st.poses, st.tips = np.array(poses), np.array(moved).reshape(-1, 2, 2)
        self._origin = poses[0][0], poses[0][1], poses[0][2]
        st.gripping = np.array(grip).reshape(-1, 2)
        st.steps += 1
        cx = math.fsum(p[0] for p in poses) / len(poses)
        cyc = math.fsum(p[1] for p in poses) / len(poses)
        # The path keeps a point per PATH_SPACING·l of travel, so it covers a long run.
        last = st.path[-1].tolist()
        if math.hypot(cx - last[0], cyc - last[1]) >= PATH_SPACING * self.geometry.l:
            # A point per PATH_SPACING·l is a few a second: copying the array then is cheap,
            # and readers get one contiguous (k, 2) array.
            st.path = np.vstack([st.path[1 - self.path_length:], [[cx, cyc]]])
