"""The outputs' rate limit on an injected clock."""

from snake_kinematics.rate_gate import RateGate


def passed(gate: RateGate, times: list[float]) -> list[float]:
    return [t for t in times if gate.open(t)]


def test_ticks_jittering_around_the_period_all_pass():
    # A 100 Hz timer whose ticks come up to ±2 ms off: every tick of a 100 Hz limit goes out
    # (a gate that counted from each output instead would let only every other one through).
    times = [0.01 * k + (0.002 if k % 2 else -0.002) for k in range(1, 200)]
    assert passed(RateGate(0.01), times) == times


def test_a_fast_stream_is_held_to_the_period_plus_one():
    times = [0.001 * k for k in range(10_000)]        # 1 kHz for 10 s
    out = passed(RateGate(0.25), times)
    assert len(out) <= 10.0 / 0.25 + 1
    assert len(out) >= 10.0 / 0.25 - 1
    assert min(b - a for a, b in zip(out, out[1:])) >= 0.125 - 1e-12


def test_zero_period_always_opens_and_a_new_period_applies_from_the_next_slot():
    gate = RateGate(0.0)
    assert passed(gate, [0.0, 0.0, 1e-6]) == [0.0, 0.0, 1e-6]
    gate.period_s = 1.0
    assert gate.open(1.0)
    assert not gate.open(1.4)
    assert gate.open(2.0)
