"""The servo motion model (no I/O): one place for how a commanded servo moves.

A servo runs from its start angle towards its target at the commanded speed, optionally
switching to a second speed (a follow-up frame) ``switch_s`` after it started, and stops at
the target. The board simulator moves its servos with it and the synchroniser predicts
arrivals with it, so the two cannot disagree. Angles in degrees, speeds in deg/s, times in s.
"""

from __future__ import annotations

import math


def distance_deg(elapsed_s: float, speed_deg_s: float, switch_s: float = math.inf,
                 final_speed_deg_s: float = 0.0) -> float:
    """Degrees run ``elapsed_s`` after the start: at ``speed_deg_s``, from ``switch_s`` on at
    ``final_speed_deg_s`` (unbounded: toward() stops it at the target)."""
    if elapsed_s <= 0.0:
        return 0.0
    if elapsed_s > switch_s:
        return switch_s * speed_deg_s + (elapsed_s - switch_s) * final_speed_deg_s
    return elapsed_s * speed_deg_s


def toward(start_deg: float, target_deg: float, run_deg: float) -> float:
    """Angle after running ``run_deg`` from ``start_deg`` towards ``target_deg`` (stops there)."""
    d = target_deg - start_deg
    return target_deg if run_deg >= abs(d) else start_deg + math.copysign(run_deg, d)


def travel_s(delta_deg: float, speed_deg_s: float, switch_s: float | None = None,
             final_speed_deg_s: float = 0.0) -> float:
    """Time to cover ``delta_deg`` (≥ 0) at ``speed_deg_s``, or with a switch to
    ``final_speed_deg_s`` after ``switch_s`` (which must come before the target)."""
    if switch_s is None:
        return delta_deg / speed_deg_s
    return switch_s + (delta_deg - speed_deg_s * switch_s) / final_speed_deg_s
