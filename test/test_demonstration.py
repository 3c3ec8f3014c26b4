"""The Demonstration and DemonstrationSet types: validation and selection."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_ros import Demonstration, DemonstrationError, DemonstrationSet, MissingNameError


def make(n: int = 5, names: tuple[str, ...] = ("x", "y"), **changes: object) -> Demonstration:
    fields: dict[str, object] = {
        "times": np.arange(n) * 0.1,
        "positions": np.arange(n * len(names), dtype=float).reshape(n, len(names)),
        "names": names,
        "label": "demo A",
    }
    fields.update(changes)
    return Demonstration(**fields)  # type: ignore[arg-type]


def test_properties_and_read_only_arrays() -> None:
    demo = make(velocities=np.ones((5, 2)))
    assert (demo.n_samples, demo.n_dims) == (5, 2)
    assert demo.duration == pytest.approx(0.4)
    assert demo.mean_rate == pytest.approx(10.0)
    np.testing.assert_array_equal(demo.start, [0, 1])
    np.testing.assert_array_equal(demo.goal, [8, 9])
    with pytest.raises(ValueError, match="read-only"):
        demo.positions[0, 0] = 1.0


def test_one_dimensional_positions_and_default_names() -> None:
    demo = Demonstration(np.arange(3.0), np.arange(3.0))
    assert demo.positions.shape == (3, 1)
    assert demo.names == ("q0",)


def test_select_reorders_dimensions_and_derivatives() -> None:
    demo = make(velocities=np.arange(10.0).reshape(5, 2))
    picked = demo.select(["y", "x"])
    assert picked.names == ("y", "x")
    np.testing.assert_array_equal(picked.positions[:, 0], demo.positions[:, 1])
    np.testing.assert_array_equal(picked.velocities[:, 1], demo.velocities[:, 0])  # type: ignore[index]
    with pytest.raises(MissingNameError, match="demo A: no dimension named z; available: x, y"):
        demo.select(["z"])


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"times": np.array([]), "positions": np.zeros((0, 2))},
         "demo A: the demonstration is empty"),
        ({"times": np.array([0.0]), "positions": np.zeros((1, 2))}, "too few samples \\(1\\)"),
        ({"times": np.array([0.0, 0.2, 0.1, 0.3, 0.4])}, "not strictly increasing at sample 2"),
        ({"times": np.array([0.0, 0.1, 0.1, 0.3, 0.4])}, "not strictly increasing at sample 2"),
        ({"positions": np.where(np.eye(5, 2) > 0, np.nan, 0.0)},
         "positions has a NaN or inf value at sample 0"),
        ({"positions": np.zeros((4, 2))}, "positions has 4 samples but times has 5"),
        ({"velocities": np.zeros((5, 3))}, "velocities shape \\(5, 3\\) differs"),
        ({"velocities": np.full((5, 2), np.inf)}, "velocities has a NaN or inf"),
        ({"names": ("x",), "positions": np.zeros((5, 2))}, "1 names for 2 dimensions"),
        ({"names": ("x", "x")}, "dimension names repeat"),
    ],
)
def test_bad_input_is_a_clear_value_error(changes: dict[str, object], message: str) -> None:
    with pytest.raises(DemonstrationError, match=message):
        make(**changes)
    assert issubclass(DemonstrationError, ValueError)


def test_set_checks_shared_dimensions() -> None:
    demos = DemonstrationSet([make(), make(7)])
    assert len(demos) == 2 and demos.names == ("x", "y") and demos.n_dims == 2
    assert isinstance(demos[:1], DemonstrationSet)
    assert [d.n_samples for d in demos.map(lambda d: d.replace(times=d.times + 1))] == [5, 7]
    with pytest.raises(DemonstrationError, match="has dimensions \\['a', 'b'\\] but demo A has"):
        DemonstrationSet([make(), make(names=("a", "b"), label="demo B")])
    with pytest.raises(DemonstrationError, match="empty"):
        DemonstrationSet([])
