"""How far FastDTW is from exact DTW on the bundled bags, and how long each takes.

Run (the fastdtw package is optional, from requirements-dev.txt)::

    python benchmarks/bench_dtw.py            # full run (≈ 5 min on 2 shared cores)
    python benchmarks/bench_dtw.py --quick    # fewer repeats, fastdtw package once per pair

Workload: every bundled bag (``bags/``, read as :mod:`lfd_ros.data.example_bags` does:
planar_c_shape and planar_s_shape x, y in m; reach_3d the 7-D pose, position in m and
quaternion; arm_7dof 7 joints in rad). For each bag, every unordered pair of its
demonstrations (i < j), and each demonstration against a 50-weight DMP's reproduction on the
same time grid (``pairs = dmp``). For each pair: lfd_ros' exact :func:`dtw_distance`, its
:func:`fastdtw_distance` at radius 1, 5, 10, and the fastdtw package at the same radii
(its window is wider for the same radius, see docs/metrics.md). Printed per bag and radius:
the relative error ``fast / exact − 1`` (median and max over the pairs) and the median
over the pairs of each call's median time over repeats, and the time ratio FastDTW / exact.
BLAS is pinned to one thread (environment variables before numpy is imported).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
             "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import gc  # noqa: E402
import itertools  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lfd_ros.data.example_bags import EXAMPLES  # noqa: E402
from lfd_ros.metrics import dtw_distance, fastdtw_distance  # noqa: E402
from lfd_ros.models.dmp import DMP  # noqa: E402

try:
    from fastdtw import fastdtw as package_fastdtw
    from scipy.spatial.distance import euclidean
except ImportError:  # pragma: no cover - optional
    package_fastdtw = None

RADII = (1, 5, 10)


def median_time(function: Callable[[], object], repeats: int) -> float:
    gc.collect()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def pairs_of(demos: list, kind: str) -> list[tuple[np.ndarray, np.ndarray]]:
    if kind == "demo pairs":
        return [(a.positions, b.positions) for a, b in itertools.combinations(demos, 2)]
    found = []
    for demo in demos:
        times = demo.times - demo.times[0]  # a DMP's time starts at 0
        model = DMP(50).fit(times, demo.positions)
        found.append((model.rollout(times=times).positions, demo.positions))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    package_repeats = 1 if args.quick else 3

    print(f"# DTW benchmark — Python {platform.python_version()}, numpy {np.__version__}, "
          f"{os.cpu_count()} CPUs, BLAS threads pinned to 1; medians over {repeats} repeats "
          f"(fastdtw package: {package_repeats})"
          + ("" if package_fastdtw is not None else "; fastdtw package not installed"))
    print()
    print("| bag (D, samples) | pairs | radius | FastDTW rel. error median / max | "
          "fastdtw pkg rel. error median / max | exact [ms] | FastDTW [ms] | "
          "fastdtw pkg [ms] | FastDTW / exact time |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for example in EXAMPLES:
        demos = list(example.read())
        sizes = [d.n_samples for d in demos]
        label = f"{example.name} ({demos[0].n_dims}, {min(sizes)}–{max(sizes)})"
        for kind in ("demo pairs", "dmp"):
            pairs = pairs_of(demos, kind)
            exact = [dtw_distance(a, b) for a, b in pairs]
            exact_time = np.median([median_time(lambda a=a, b=b: dtw_distance(a, b), repeats)
                                    for a, b in pairs])
            for radius in RADII:
                ours = np.array([fastdtw_distance(a, b, radius) for a, b in pairs])
                ours_error = ours / exact - 1.0
                ours_time = np.median([
                    median_time(lambda a=a, b=b, r=radius: fastdtw_distance(a, b, r), repeats)
                    for a, b in pairs])
                package_cell, package_time_cell = "—", "—"
                if package_fastdtw is not None:
                    values, times = [], []
                    for a, b in pairs:
                        try:
                            values.append(package_fastdtw(a, b, radius=radius, dist=euclidean)[0])
                        except IndexError:  # slaypni/fastdtw issue #17 (odd lengths)
                            values.append(np.nan)
                            continue
                        times.append(median_time(
                            lambda a=a, b=b, r=radius: package_fastdtw(a, b, radius=r,
                                                                       dist=euclidean),
                            package_repeats))
                    errors = np.array(values) / exact - 1.0
                    failed = int(np.isnan(errors).sum())
                    if failed < len(pairs):
                        package_cell = (f"{np.nanmedian(errors):.2e} / {np.nanmax(errors):.2e}"
                                        + (f" ({failed} failed)" if failed else ""))
                        package_time_cell = f"{np.median(times) * 1e3:.1f}"
                    else:
                        package_cell = f"all {failed} failed"
                print(f"| {label} | {kind} ({len(pairs)}) | {radius} | "
                      f"{np.median(ours_error):.2e} / {ours_error.max():.2e} | {package_cell} | "
                      f"{exact_time * 1e3:.1f} | {ours_time * 1e3:.1f} | {package_time_cell} | "
                      f"{ours_time / exact_time:.2f} |")


if __name__ == "__main__":
    main()
