"""Book-keeping of one move of the gait planner: when it went out, the joints it waits for,
their estimated arrivals (hence the spread) and the predicted end (no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass, field

from snake_msgs_py.contract import arrival_spread_s

from snake_gait.planner_types import Target
from snake_gait.tables import Row

# The furthest ahead of the last report (s) a move's end is predicted; a later end waits
# for the next report, which predicts it again from fresher data.
MAX_PREDICT_AHEAD_S = 0.1
# A joint keeps up when it covered at least this share of its commanded speed × time
# between the last two reports.
MIN_PROGRESS_SHARE = 0.5


@dataclass
class Move:
    """The move in progress: its target, times (s), tracked joints and arrival estimates."""

    target: Target
    published_s: float
    start_deg: Row | None
    deadline_s: float | None = None       # timed stepping
    timeout_from_s: float | None = None   # closed loop: feedback exists since
    arrived: bool = False
    arrival_estimates_s: dict[int, float] = field(default_factory=dict)
    joints_tracked: tuple[int, ...] = ()
    spread_ms: float | None = None
    predicted_end_s: float | None = None  # closed loop: when every joint gets there

    def track_arrival(self, now_s: float, pose: Row, tolerance_deg: float) -> None:
        """Estimate each joint's arrival (t + |err|/speed at its first sample within tolerance)."""
        if now_s < self.published_s or self.spread_ms is not None:
            return
        goal, speeds = self.target.positions_deg, self.target.speeds_deg_s
        for j in self.joints_tracked:
            if j in self.arrival_estimates_s:
                continue
            err = abs(pose[j] - goal[j])
            if err <= tolerance_deg:
                self.arrival_estimates_s[j] = now_s + err / speeds[j]
        self._close_spread()

    def estimate_remaining_arrivals(self, at_s: float, pose: Row) -> None:
        """A predicted arrival: the joints not yet within tolerance arrive at t + |err|/speed."""
        if self.spread_ms is not None:
            return
        goal, speeds = self.target.positions_deg, self.target.speeds_deg_s
        for j in self.joints_tracked:
            if j not in self.arrival_estimates_s:
                self.arrival_estimates_s[j] = at_s + abs(pose[j] - goal[j]) / speeds[j]
        self._close_spread()

    def _close_spread(self) -> None:
        if self.joints_tracked and len(self.arrival_estimates_s) == len(self.joints_tracked):
            spread_s = arrival_spread_s(self.arrival_estimates_s.values())
            if spread_s is not None:
                self.spread_ms = spread_s * 1000.0

    def closing_in(self, previous_s: float, previous: Row, now_s: float | None,
                   pose: Row | None) -> bool:
        """Whether some joint went towards its target at MIN_PROGRESS_SHARE of its speed or
        more between two reports (deg at s): the move is still under way."""
        if pose is None or now_s is None or now_s <= previous_s:
            return False
        dt = now_s - previous_s
        return any(v > 0.0 and abs(a - g) - abs(b - g) >= MIN_PROGRESS_SHARE * v * dt
                   for a, b, g, v in zip(previous, pose, self.target.positions_deg,
                                         self.target.speeds_deg_s))

    def predict_end(self, now_s: float, pose: Row, previous_s: float, previous: Row,
                    tolerance_deg: float) -> float | None:
        """When (s) every joint reaches the target at its speed, if all keep up; else None.

        Needs two reports (previous at previous_s, pose at now_s) during the move: a joint
        outside the tolerance must have covered at least MIN_PROGRESS_SHARE of its commanded
        speed × time between them (a stuck or slow joint gives no prediction, and the move
        waits for feedback and its timeout). None too when the end is further ahead than
        MAX_PREDICT_AHEAD_S.
        """
        if (self.arrived or self.start_deg is None or previous_s < self.published_s
                or now_s <= previous_s):
            return None
        dt = now_s - previous_s
        end = now_s
        for j, (p, g, v) in enumerate(zip(pose, self.target.positions_deg,
                                          self.target.speeds_deg_s)):
            err = abs(p - g)
            if err <= tolerance_deg:
                end = max(end, now_s + (err / v if v > 0.0 else 0.0))
                continue
            if v <= 0.0 or abs(previous[j] - g) - err < MIN_PROGRESS_SHARE * v * dt:
                return None
            end = max(end, now_s + err / v)
        return end if end - now_s <= MAX_PREDICT_AHEAD_S else None
