#!/usr/bin/env python3
"""How far the model's odometry can be off: the basis of the odom covariance defaults.

The world model has no ground truth to compare with (no measured runs yet), so this measures
its sensitivity to what it does not know: the chassis' travel and turn per Table 1 cycle (the
second cycle) when (a) every friction coefficient is off by up to a factor of 2 (3^4 = 81
combinations of ×0.5, ×1, ×2), and (b) the joints carry a calibration offset uniform in ±1°.
Treating the error per cycle as a random walk in distance gives the variance per metre:
rms error² / travel per cycle. Prints the figures (and the node defaults beside them).

Run: .venv/bin/python src/snake_kinematics/scripts/odom_drift.py [--offset-runs 20]
"""

from __future__ import annotations

import argparse
import itertools
import math

import numpy as np

from snake_kinematics import body, chassis, friction, world

# Table 1 of Khan et al., degrees (a local copy: packages do not import snake_gait).
TABLE1_DEG = np.array([(-45, 45, -45, 45), (-3, 19, -30, 38), (35, -25, 13, 3), (45, -45, 45, -45),
                       (1, -17, 28, -37), (-36, 27, -16, 0), (-45, 45, -45, 45)], dtype=float)
L = body.DEFAULT_HALF_LENGTH_M
STEP_RAD = math.radians(2.0)     # the node's default world_step_rad


def second_cycle(rows_rad: np.ndarray, fr: friction.Friction) -> np.ndarray:
    """Chassis change (dx m, dy m, dyaw rad) over the second of two Table 1 cycles."""
    model = world.WorldModel(4, body.CrossGeometry(L), fr, max_step_rad=STEP_RAD)
    model.reset(rows_rad[0])
    tracker = chassis.ChassisTracker()
    out = [tracker.update(model.state.poses)]
    for _ in range(2):
        for row in rows_rad[1:]:
            model.update(row)
            out.append(tracker.update(model.state.poses))
    a, b = np.array(out[6]), np.array(out[12])
    return np.array([b[0] - a[0], b[1] - a[1], float(body.wrap_angle(b[2] - a[2]))])


def main() -> None:
    """Print the per-metre variances of both error sources."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--offset-runs', type=int, default=20)
    args = parser.parse_args()
    rows = np.radians(TABLE1_DEG)
    nominal = second_cycle(rows, friction.Friction())
    travel = math.hypot(nominal[0], nominal[1])
    print(f'nominal friction: chassis travel {travel:.4f} m ({travel / L:.2f}·l) per cycle, '
          f'turn {math.degrees(nominal[2]):+.3f}°')
    base = friction.Friction()
    errors = []
    for f in itertools.product((0.5, 1.0, 2.0), repeat=4):
        fr = friction.Friction(base.forward * f[0], base.backward * f[1], base.lateral * f[2],
                               base.connector * f[3])
        errors.append(second_cycle(rows, fr) - nominal)
    err = np.array(errors)
    err[:, 2] = body.wrap_angle(err[:, 2])
    ms = (err ** 2).mean(axis=0)
    print(f'(a) friction ×0.5..×2, {len(err)} runs: rms error per cycle x {math.sqrt(ms[0]):.4f} m, '
          f'y {math.sqrt(ms[1]):.4f} m, yaw {math.degrees(math.sqrt(ms[2])):.3f}°')
    print(f'    variance per metre: x {ms[0] / travel:.2e} m²/m, y {ms[1] / travel:.2e} m²/m, '
          f'yaw {ms[2] / travel:.2e} rad²/m')
    rng = np.random.default_rng(1)
    yaws = []
    for _ in range(args.offset_runs):
        offset = np.radians(rng.uniform(-1.0, 1.0, 4))
        yaws.append(second_cycle(rows + offset[None, :], friction.Friction())[2] - nominal[2])
    ms_yaw = float(np.mean(np.square(yaws)))
    print(f'(b) joint offsets uniform ±1°, {args.offset_runs} runs: rms turn error per cycle '
          f'{math.degrees(math.sqrt(ms_yaw)):.3f}°, variance per metre {ms_yaw / travel:.2e} rad²/m')


if __name__ == '__main__':
    main()
