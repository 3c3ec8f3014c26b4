"""lfd_ros' serial-chain kinematics beside Pinocchio's, on the bundled robots, in one run.

    python benchmarks/bench_kinematics.py [--repeats 7]

Pinocchio (``pip install -r benchmarks/requirements-jtds.txt``: pin 4.1.0, ~380 MB) is
optional: without it only lfd_ros is timed. For each bundled robot (Panda, iiwa 14), from
the same URDF text: the largest difference of the flange position and of the geometric
Jacobian (base frame, at the flange: Pinocchio's ``LOCAL_WORLD_ALIGNED``) over 1000
random configurations within the joint limits; then the time of one call for one
configuration (what a control tick does: position and position Jacobian) and for a batch
of 10 000 (what a fit does), each the median over ``--repeats`` runs of the median call.
BLAS is pinned to one thread.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lfd_ros.kinematics import BUNDLED_ROBOTS, bundled_chain, bundled_urdf  # noqa: E402

try:
    import pinocchio
except ImportError:
    pinocchio = None


def call_time(call: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the median time of ``calls`` calls, s."""
    medians = []
    for _ in range(repeats):
        times = np.empty(calls)
        for k in range(calls):
            start = time.perf_counter()
            call()
            times[k] = time.perf_counter() - start
        medians.append(np.median(times))
    return float(np.median(medians))


def robot_rows(name: str, tip: str, repeats: int, rng: np.random.Generator) -> None:
    """Print the rows of one bundled robot: lfd_ros, then Pinocchio when installed."""
    chain = bundled_chain(name)
    q = rng.uniform(chain.lower, chain.upper, (1000, chain.n_joints))
    batch = rng.uniform(chain.lower, chain.upper, (10_000, chain.n_joints))
    one = q[0]

    single = call_time(lambda: chain.position_and_jacobian(one), 2000,
                       repeats) * 1e6
    many = call_time(lambda: chain.jacobian(batch), 3, repeats) * 1e3
    print(f"{name:<8} {'lfd_ros':<10} {'':>11} {'':>10} {single:>17.1f} {many:>13.1f}")
    if pinocchio is None:
        return
    model = pinocchio.buildModelFromXML(bundled_urdf(name))
    data = model.createData()
    frame = model.getFrameId(tip)
    world = pinocchio.ReferenceFrame.LOCAL_WORLD_ALIGNED
    dp = dj = 0.0
    for configuration in q:
        pinocchio.framesForwardKinematics(model, data, configuration)
        position = data.oMf[frame].translation
        jacobian = pinocchio.computeFrameJacobian(model, data, configuration, frame, world)
        dp = max(dp, float(np.abs(position - chain.position(configuration)).max()))
        dj = max(dj, float(np.abs(jacobian - chain.jacobian(configuration)).max()))

    def theirs_one() -> None:
        pinocchio.framesForwardKinematics(model, data, one)
        pinocchio.computeFrameJacobian(model, data, one, frame, world)

    def theirs_many() -> None:
        for configuration in batch:
            pinocchio.computeFrameJacobian(model, data, configuration, frame, world)

    single = call_time(theirs_one, 2000, repeats) * 1e6
    many = call_time(theirs_many, 3, repeats) * 1e3
    print(f"{'':<8} {'pinocchio':<10} {dp:>11.1e} {dj:>10.1e} {single:>17.1f} "
          f"{many:>13.1f}")



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print(f"pinocchio: {pinocchio.__version__ if pinocchio else 'not installed'}; "
          f"{os.cpu_count()} cores; medians of {args.repeats} runs\n")
    print(f"{'robot':<8} {'library':<10} {'max |Δp| m':>11} {'max |ΔJ|':>10} "
          f"{'one q: p + Jp µs':>17} {'10 000 q: ms':>13}")
    rng = np.random.default_rng(0)
    for name, (_, tip) in BUNDLED_ROBOTS.items():
        robot_rows(name, tip, args.repeats, rng)

if __name__ == "__main__":
    main()
