"""The slave's PID: convergence on a mass–damper, derivative on the measurement (no kick,
filtered), output limits, conditional-integration anti-windup (against plain
integration), and refusal of bad gains, bad dt and NaN inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings
from lfd_ros.control.pid import PID, PIDGains

DT = 0.002
#: Closed-loop poles well damped on m = 1 kg, b = 2 N s/m.
GAINS = {"kp": 900.0, "ki": 2700.0, "kd": 60.0, "derivative_time_constant": 0.01}


def step_response(gains: PIDGains, duration: float = 4.0, disturbance: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Position and effort of a 1 kg, 2 N s/m mass under PID to a unit step from rest."""
    plant = MassDamper(MassDamperSettings(mass=1.0, damping=2.0), [0.0])
    pid = PID(gains, 1)
    positions, efforts = [], []
    for _ in range(round(duration / DT)):
        effort = pid.update([1.0], plant.position, DT)
        plant.step(effort, [disturbance], DT)
        positions.append(plant.position[0])
        efforts.append(effort[0])
    return np.array(positions), np.array(efforts)


def test_converges_to_a_step_with_bounded_overshoot() -> None:
    positions, _ = step_response(PIDGains(**GAINS))
    assert positions.max() < 1.15
    assert np.abs(positions[int(3.0 / DT):] - 1.0).max() < 1e-4


def test_the_integral_removes_a_constant_disturbance_that_pd_leaves() -> None:
    with_integral, _ = step_response(PIDGains(**GAINS), disturbance=-20.0)
    pd_only, _ = step_response(PIDGains(**{**GAINS, "ki": 0.0}), disturbance=-20.0)
    assert abs(with_integral[-1] - 1.0) < 1e-4
    assert pd_only[-1] == pytest.approx(1.0 - 20.0 / 900.0, abs=1e-4)  # f / kp


def test_no_derivative_kick_on_a_reference_step() -> None:
    pid = PID(PIDGains(kp=2.0, kd=50.0), 2)
    for _ in range(5):
        pid.update([0.0, 0.0], [0.1, -0.2], DT)
    output = pid.update([1.0, -3.0], [0.1, -0.2], DT)  # the reference jumps, y does not
    np.testing.assert_allclose(output, 2.0 * np.array([0.9, -2.8]))
    assert not pid.terms.derivative.any()


def test_derivative_acts_on_the_measurement_through_the_filter() -> None:
    kd, tau = 3.0, 0.02
    unfiltered = PID(PIDGains(kd=kd), 1)
    filtered = PID(PIDGains(kd=kd, derivative_time_constant=tau), 1)
    for pid in (unfiltered, filtered):
        assert pid.update([0.0], [0.0], DT)[0] == 0.0  # the first update has no derivative
    jump = 0.01
    assert unfiltered.update([0.0], [jump], DT)[0] == pytest.approx(-kd * jump / DT)
    first = filtered.update([0.0], [jump], DT)[0]
    assert first == pytest.approx(-kd * jump / (tau + DT))
    second = filtered.update([0.0], [jump], DT)[0]  # y holds: the estimate decays
    assert second == pytest.approx(first * tau / (tau + DT))


def test_output_limits_per_axis() -> None:
    pid = PID(PIDGains(kp=10.0, output_lower=[-1.0, -5.0], output_upper=[2.0, 5.0]), 2)
    np.testing.assert_allclose(pid.update([1.0, -1.0], [0.0, 0.0], DT), [2.0, -5.0])
    assert pid.saturated.tolist() == [True, True]
    np.testing.assert_allclose(pid.update([0.05, 0.0], [0.0, 0.0], DT), [0.5, 0.0])
    assert not pid.saturated.any()


def ticks_to_leave_saturation(anti_windup: bool) -> tuple[int, float]:
    """Saturate high for 5 s against a stuck measurement, then reverse the error; the
    number of ticks until the output drops below the upper limit, and the integral at
    the end of the saturation."""
    pid = PID(PIDGains(kp=1.0, ki=10.0, output_lower=-2.0, output_upper=2.0,
                       anti_windup=anti_windup), 1)
    outputs, integrals = [], []
    for _ in range(int(5.0 / DT)):
        outputs.append(pid.update([1.0], [0.0], DT)[0])
        integrals.append(pid.integral[0])
    saturated = np.flatnonzero(np.array(outputs) == 2.0)
    assert saturated[0] < int(0.2 / DT) and (np.diff(saturated) == 1).all()  # and stays
    if anti_windup:  # never grows while saturated in the same direction
        assert np.all(np.diff(integrals[saturated[0]:]) <= 0.0)
        assert max(integrals) <= 2.0 - 1.0 + 1e-12  # upper − P
    for tick in range(1, 100_000):
        if pid.update([-1.0], [0.0], DT)[0] < 2.0:
            return tick, integrals[-1]
    raise AssertionError("never left saturation")


def test_anti_windup_leaves_saturation_at_once_when_the_error_reverses() -> None:
    ticks, integral = ticks_to_leave_saturation(anti_windup=True)
    assert ticks == 1
    assert integral == pytest.approx(1.0)
    wound_ticks, wound_integral = ticks_to_leave_saturation(anti_windup=False)
    assert wound_integral == pytest.approx(50.0)  # k_i · e · 5 s
    assert wound_ticks > 100 * ticks  # 2.4 s of wrong-way output


def test_anti_windup_reduces_overshoot_with_limited_effort() -> None:
    limits = {"output_lower": -40.0, "output_upper": 40.0}
    clamped, efforts = step_response(PIDGains(**GAINS, **limits), duration=6.0)
    wound, _ = step_response(PIDGains(**GAINS, **limits, anti_windup=False), duration=6.0)
    assert np.abs(efforts).max() <= 40.0
    assert clamped.max() - 1.0 < 0.5 * (wound.max() - 1.0)
    assert abs(clamped[-1] - 1.0) < 1e-3


def test_feedforward_is_added_inside_the_limits() -> None:
    pid = PID(PIDGains(kp=1.0, output_lower=-1.0, output_upper=1.0), 1)
    assert pid.update([0.2], [0.0], DT, feedforward=[0.5])[0] == pytest.approx(0.7)
    assert pid.update([0.2], [0.0], DT, feedforward=[5.0])[0] == 1.0


def test_reset_forgets_integral_and_derivative() -> None:
    pid = PID(PIDGains(kp=1.0, ki=1.0, kd=1.0), 1)
    pid.update([1.0], [0.0], DT)
    pid.update([1.0], [0.5], DT)
    pid.reset()
    assert pid.integral[0] == 0.0
    # No derivative on the first update after a reset, however far y moved.
    assert pid.update([0.0], [3.0], DT)[0] == pytest.approx(-3.0 - 3.0 * DT)  # P + I
    pid.reset(integral=[0.25])
    assert pid.integral[0] == 0.25


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf])
def test_bad_dt_is_refused_naming_dt(dt: float) -> None:
    pid = PID(PIDGains(kp=1.0), 1)
    with pytest.raises(ValueError, match="dt must be a finite number > 0"):
        pid.update([1.0], [0.0], dt)


def test_nan_inputs_are_refused_and_leave_the_state_alone() -> None:
    pid = PID(PIDGains(kp=1.0, ki=1.0), 2)
    pid.update([1.0, 1.0], [0.0, 0.0], DT)
    integral = pid.integral.copy()
    with pytest.raises(ValueError, match="reference has a NaN or inf value"):
        pid.update([math.nan, 1.0], [0.0, 0.0], DT)
    with pytest.raises(ValueError, match="measurement has a NaN or inf value"):
        pid.update([1.0, 1.0], [0.0, math.inf], DT)
    with pytest.raises(ValueError, match="feedforward has a NaN or inf value"):
        pid.update([1.0, 1.0], [0.0, 0.0], DT, feedforward=[math.nan, 0.0])
    with pytest.raises(ValueError, match=r"reference must have shape \(2,\)"):
        pid.update([1.0], [0.0, 0.0], DT)
    np.testing.assert_array_equal(pid.integral, integral)


@pytest.mark.parametrize(("change", "message"), [
    ({"kp": -1.0}, r"kp = -1.0: must be a finite number >= 0"),
    ({"ki": [1.0, -2.0]}, r"ki\[1\] = -2.0: must be a finite number >= 0"),
    ({"kd": math.nan}, "kd"),
    ({"derivative_time_constant": -0.1}, "derivative_time_constant"),
    ({"output_lower": 1.0, "output_upper": -1.0}, "output_lower .* exceeds output_upper"),
    ({"output_lower": math.nan}, r"output_lower = nan: must be a number"),
])
def test_bad_gains_are_refused_naming_the_field(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PIDGains(**change)


def test_gains_of_the_wrong_size_are_refused() -> None:
    with pytest.raises(ValueError, match="kp must be a number or 3 numbers"):
        PID(PIDGains(kp=[1.0, 2.0]), 3)
