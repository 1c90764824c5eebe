"""The discrete serpenoid gait for open spaces (lateral undulation), sampled into rows (no rclpy).

Hirose's serpenoid curve, in the joint form of Saito, Fukaya and Iwasaki (2002):
θ_i(t) = α·sin(ωt + (i−1)β) + γ, with amplitude α, phase lag β between neighbouring joints,
ω = 2πf and a turning offset γ. The paper recommends lateral undulation for open ground and
its own gait for narrow spaces; this module gives the former as a GaitTable, so the planner
steps it like any table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_msgs_py.contract import JOINT_LIMIT_DEG

from snake_gait.errors import GaitTableError
from snake_gait.tables import GaitTable, Row, make_gait


# Slowest serpenoid frequency (Hz) other than 0: a period of 100 s; a lower one stretches
# every move towards never arriving (1e-300 Hz: moves of 1e299 s).
MIN_FREQUENCY_HZ = 0.01


@dataclass(frozen=True)
class SerpenoidParams:
    """Serpenoid settings: angles in degrees, frequency in Hz (0 = as fast as the speed limit allows)."""

    amplitude_deg: float = 30.0
    phase_lag_deg: float = 90.0
    frequency_hz: float = 0.25
    offset_deg: float = 0.0
    rows_per_cycle: int = 8
    joints: int = 4

    def validated(self, limit_deg: float = JOINT_LIMIT_DEG) -> 'SerpenoidParams':
        """Return self, or raise GaitTableError naming the bad setting."""
        for name in ('amplitude_deg', 'phase_lag_deg', 'frequency_hz', 'offset_deg'):
            if not math.isfinite(getattr(self, name)):
                raise GaitTableError(
                    f'serpenoid {name} {getattr(self, name)}; expected a finite value')
        if self.amplitude_deg <= 0.0:
            raise GaitTableError(f'serpenoid amplitude {self.amplitude_deg}°; expected > 0')
        if abs(self.amplitude_deg) + abs(self.offset_deg) > limit_deg + 1e-9:
            raise GaitTableError(
                f'serpenoid amplitude {self.amplitude_deg:g}° + |offset| {abs(self.offset_deg):g}°'
                f' exceeds the joint limit {limit_deg:g}°; expected amplitude + |offset| ≤ limit')
        if self.frequency_hz != 0.0 and not self.frequency_hz >= MIN_FREQUENCY_HZ:
            raise GaitTableError(f'serpenoid frequency {self.frequency_hz:g} Hz; expected 0 (as fast'
                                 f' as the speed limit allows) or at least {MIN_FREQUENCY_HZ:g}')
        if self.rows_per_cycle < 3:
            raise GaitTableError(
                f'serpenoid rows per cycle {self.rows_per_cycle}; expected at least 3')
        if self.joints < 1:
            raise GaitTableError(f'serpenoid joints {self.joints}; expected at least 1')
        return self


def serpenoid_angles_deg(params: SerpenoidParams, t_s: float) -> Row:
    """Joint angles (deg) of the continuous serpenoid at time t_s (s), ω = 2π·frequency."""
    omega = 2.0 * math.pi * params.frequency_hz
    return _angles(params, omega * t_s)


def _angles(params: SerpenoidParams, phase_rad: float) -> Row:
    beta = math.radians(params.phase_lag_deg)
    return tuple(params.amplitude_deg * math.sin(phase_rad + i * beta) + params.offset_deg
                 for i in range(params.joints))


def serpenoid_gait(params: SerpenoidParams, limit_deg: float = JOINT_LIMIT_DEG,
                   name: str = 'serpenoid') -> GaitTable:
    """The serpenoid sampled at rows_per_cycle phases per period, as a validated GaitTable.

    Row k holds θ at ωt = 2πk/N. With a frequency, every move lasts at least 1/(f·N) s; when
    the speed limit needs longer, the gait runs slower than f rather than faster than the
    servos can.
    """
    params = params.validated(limit_deg)
    n = params.rows_per_cycle
    rows = [_angles(params, 2.0 * math.pi * k / n) for k in range(n)]
    min_move = 1.0 / (params.frequency_hz * n) if params.frequency_hz > 0.0 else 0.0
    source = (f'serpenoid α={params.amplitude_deg:g}° β={params.phase_lag_deg:g}°'
              f' f={params.frequency_hz:g} Hz γ={params.offset_deg:g}° N={n}'
              f' joints={params.joints}')
    return make_gait(name, rows, source=source, limit_deg=limit_deg, min_move_time_s=min_move)
