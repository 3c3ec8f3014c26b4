"""The scripted humans: the reference they follow, the therapist's correcting push, the
child's weak, late, trembling effort (deterministic given the seed), and a whole
tele-cooperative demonstration loop (therapist on the master, child on the slave, PID
tracking, force feedback) in which the therapist's correction keeps the slave closer to
the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_ros.control.coupling import CouplingSettings, ForceCoupling
from lfd_ros.control.mapping import JointMapping
from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings
from lfd_ros.control.pid import PID, PIDGains
from lfd_ros.control.scripted_human import (
    ChildSettings,
    ReferenceTrajectory,
    ScriptedChild,
    ScriptedTherapist,
    TherapistSettings,
)

DT = 0.002


def reach(duration: float = 3.0) -> ReferenceTrajectory:
    times = np.linspace(0.0, duration, 301)
    s = times / duration
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    return ReferenceTrajectory(times, np.column_stack([0.3 * s, 0.1 * np.sin(np.pi * s)]))


# --- reference ---------------------------------------------------------------------------

def test_reference_interpolates_and_holds_outside() -> None:
    reference = ReferenceTrajectory([0.0, 1.0, 2.0], [[0.0], [1.0], [3.0]])
    position, velocity = reference.at(0.5)
    np.testing.assert_allclose(position, [0.5])
    np.testing.assert_allclose(velocity, [1.25])  # gradients 1 and 1.5, interpolated
    np.testing.assert_allclose(reference.at(-1.0)[0], [0.0])
    np.testing.assert_allclose(reference.at(5.0)[0], [3.0])
    assert not reference.at(5.0)[1].any() and not reference.at(-1.0)[1].any()
    assert reference.duration == 2.0


@pytest.mark.parametrize(("times", "positions", "message"), [
    ([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]], r"times\[2\] = 1.0 after times\[1\] = 1.0"),
    ([0.0], [[0.0]], "at least 2 samples"),
    ([0.0, 1.0], [[0.0], [math.nan]], "finite"),
    ([0.0, 1.0], [[0.0, 1.0]], r"positions must have shape \(2, D\)"),
])
def test_bad_references_are_refused(times: list, positions: list, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ReferenceTrajectory(times, positions)


# --- therapist ----------------------------------------------------------------------------

def test_the_therapist_corrects_the_slave_deviation_with_its_stiffness() -> None:
    reference = reach()
    stiffness = np.column_stack([np.linspace(50.0, 250.0, 301), np.full(301, 80.0)])
    therapist = ScriptedTherapist(reference, TherapistSettings(correction_stiffness=stiffness))
    time = 1.5
    target, target_velocity = reference.at(time)
    lagging_slave = target - np.array([0.02, -0.01])
    out = therapist.effort(time, target, target_velocity, lagging_slave)
    np.testing.assert_allclose(out.stiffness, [150.0, 80.0])
    np.testing.assert_allclose(out.correction, [150.0 * 0.02, 80.0 * -0.01])
    # The master is on the reference: the whole push is the correction, toward the
    # reference from the slave's side (the master is pushed further ahead).
    np.testing.assert_allclose(out.effort, out.correction)
    on_track = therapist.effort(time, target, target_velocity, target, target_velocity)
    np.testing.assert_array_equal(on_track.effort, [0.0, 0.0])


def test_the_therapist_moves_the_master_along_the_reference() -> None:
    reference = reach()
    therapist = ScriptedTherapist(reference, TherapistSettings(correction_stiffness=0.0))
    master = MassDamper(MassDamperSettings(mass=1.0, damping=5.0), reference.positions[0])
    errors = []
    for k in range(round(3.5 / DT)):
        time = k * DT
        position, velocity = master.state
        push = therapist.effort(time, position, velocity, position).effort
        master.step(push, None, DT)
        errors.append(np.linalg.norm(master.position - reference.at(time + DT)[0]))
    assert max(errors) < 0.02 and errors[-1] < 1e-3


def test_bad_therapist_settings_are_refused() -> None:
    with pytest.raises(ValueError,
                       match=r"correction_stiffness = -1\.0: must be a finite number >= 0"):
        TherapistSettings(correction_stiffness=-1.0)
    with pytest.raises(ValueError, match=r"correction_stiffness must be a number or of shape"):
        ScriptedTherapist(reach(), TherapistSettings(correction_stiffness=np.ones((5, 2))))
    with pytest.raises(ValueError, match="slave_position has a NaN or inf value"):
        ScriptedTherapist(reach(), TherapistSettings()).effort(
            0.0, [0.0, 0.0], [0.0, 0.0], [math.nan, 0.0])


# --- child --------------------------------------------------------------------------------

def child_efforts(settings: ChildSettings, n: int = 500) -> np.ndarray:
    child = ScriptedChild(settings, 2)
    return np.array([child.effort(k * DT, [1.0, -1.0], [0.0, 0.0], [0.0, 0.0])
                     for k in range(n)])


def test_the_child_is_deterministic_given_the_seed() -> None:
    settings = ChildSettings(seed=4)
    first = child_efforts(settings)
    np.testing.assert_array_equal(first, child_efforts(settings))
    assert not np.allclose(first, child_efforts(ChildSettings(seed=5)))
    child = ScriptedChild(settings, 2)
    again = [child.effort(k * DT, [1.0, -1.0], [0.0, 0.0], [0.0, 0.0]) for k in range(500)]
    child.reset()
    after_reset = [child.effort(k * DT, [1.0, -1.0], [0.0, 0.0], [0.0, 0.0])
                   for k in range(500)]
    np.testing.assert_array_equal(again, after_reset)


def test_the_child_reacts_late_and_weakly() -> None:
    child = ScriptedChild(ChildSettings(gain=15.0, delay=0.3, tremor_amplitude=0.0,
                                        noise_std=0.0), 1)
    efforts = []
    for k in range(1000):
        time = k * DT
        target = [1.0] if time >= 1.0 else [0.0]  # a target step at 1 s
        efforts.append(child.effort(time, target, [0.0], [0.0])[0])
    times = np.arange(1000) * DT
    assert not np.any(np.array(efforts)[times < 1.3 - 1e-9])
    np.testing.assert_allclose(np.array(efforts)[times >= 1.3 + 1e-9], 15.0)


def test_the_child_trembles_at_its_frequency() -> None:
    child = ScriptedChild(ChildSettings(gain=0.0, tremor_amplitude=2.0, tremor_frequency=5.0,
                                        noise_std=0.0), 1)
    efforts = np.array([child.effort(k * DT, [0.0], [0.0], [0.0])[0] for k in range(2000)])
    assert np.abs(efforts).max() == pytest.approx(2.0, rel=1e-3)
    spectrum = np.abs(np.fft.rfft(efforts))
    frequencies = np.fft.rfftfreq(efforts.size, DT)
    assert frequencies[spectrum.argmax()] == pytest.approx(5.0)


def test_the_child_refuses_time_going_back_and_bad_inputs() -> None:
    child = ScriptedChild(ChildSettings(), 1)
    child.effort(1.0, [0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match="earlier than the last call"):
        child.effort(0.5, [0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match="target has a NaN or inf value"):
        child.effort(2.0, [math.nan], [0.0], [0.0])
    with pytest.raises(ValueError, match="delay must be a non-negative finite number"):
        ChildSettings(delay=-0.1)
    with pytest.raises(ValueError, match="tremor_frequency"):
        ChildSettings(tremor_frequency=0.0)


# --- a whole tele-cooperative demonstration ------------------------------------------------

def demonstrate(correction_stiffness: float, seed: int = 0) -> dict[str, np.ndarray]:
    """Therapist on a master (1 kg, 5 N s/m), child on a slave (2 kg, 8 N s/m) that tracks
    the mapped master with a PID; force feedback from the slave to the master. Returns
    the recorded slave deviation from the reference and the coupling force."""
    reference = reach()
    mapping = JointMapping(2, (0, 1))
    therapist = ScriptedTherapist(reference, TherapistSettings(
        tracking_stiffness=300.0, tracking_damping=30.0,
        correction_stiffness=correction_stiffness))
    child = ScriptedChild(ChildSettings(gain=10.0, delay=0.3, tremor_amplitude=2.0,
                                        noise_std=0.5, seed=seed), 2)
    start = reference.positions[0]
    master = MassDamper(MassDamperSettings(mass=1.0, damping=5.0), start)
    slave = MassDamper(MassDamperSettings(mass=2.0, damping=8.0), start)
    tracking = PID(PIDGains(kp=400.0, ki=100.0, kd=40.0, derivative_time_constant=0.01,
                            output_lower=-60.0, output_upper=60.0), 2)
    feedback = ForceCoupling(CouplingSettings(stiffness=100.0, damping=2.0, max_force=20.0),
                             2)
    deviations, forces, gaps = [], [], []
    for k in range(round(3.5 / DT)):
        time = k * DT
        x_m, v_m = master.state
        x_s, v_s = slave.state
        target, _ = reference.at(time)
        slave_effort = tracking.update(mapping.map(x_m), x_s, DT)
        child_effort = child.effort(time, target, x_s, v_s)
        coupling = feedback.force(x_s, x_m, v_m)
        push = therapist.effort(time, x_m, v_m, x_s, v_s).effort
        master.step(push, coupling.force, DT)
        slave.step(slave_effort, child_effort, DT)
        deviations.append(np.linalg.norm(x_s - target))
        forces.append(coupling.force)
        gaps.append(x_s - x_m)
    return {"deviation": np.array(deviations), "force": np.array(forces),
            "gap": np.array(gaps)}


def test_the_therapist_correction_keeps_the_slave_closer_to_the_reference() -> None:
    corrected = demonstrate(150.0)
    uncorrected = demonstrate(0.0)
    assert corrected["deviation"].mean() < 0.8 * uncorrected["deviation"].mean()
    assert corrected["deviation"].max() < uncorrected["deviation"].max()
    # The therapist felt the slave: the force pulls the master toward it (the damping
    # term aside, it is along the gap between the arms), within its limit.
    assert np.linalg.norm(corrected["force"], axis=1).max() <= 20.0 + 1e-9
    along = np.einsum("ij,ij->i", corrected["force"], corrected["gap"])
    big = np.linalg.norm(corrected["gap"], axis=1) > 5e-3
    assert big.any() and (along[big] > 0).mean() > 0.9
