"""Recording tele-cooperative demonstrations into rosbag2 (mcap) bags, without holding up
the control tick.

While a recording runs, the node hands each sample over as plain numbers
(:meth:`DemonstrationRecorder.joint_state`, :meth:`~DemonstrationRecorder.pose`,
:meth:`~DemonstrationRecorder.effort`, :meth:`~DemonstrationRecorder.wrench`: one list
append each); :meth:`~DemonstrationRecorder.
stop` passes the buffer to a worker thread, which serialises it with
:class:`lfd_ros.data.bags.BagWriter` into ``<record_directory>/.writing/<name>`` and then
renames the finished bag to ``<record_directory>/<name>``: a bag at the returned path is
complete (its ``metadata.yaml`` written) or not there yet.

Each bag holds one demonstration, marked like the bundled bags: ``/demonstration_active``
(``std_msgs/Bool``) True at the start and False at the stop. Every sample is stamped, in
its header and as its bag time, with its arrival time on the node's wall clock (the clock
of the markers), so ``read_demonstrations(path, topic, split="marker",
marker_topic="/demonstration_active")`` and ``lfd fit`` cut it whatever clock the robots
stamp with.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lfd_ros.data import bags
from lfd_ros.data import conversions as conv

__all__ = ["MARKER_TOPIC", "WRENCH_STAMPED", "DemonstrationRecorder"]

MARKER_TOPIC = "/demonstration_active"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"


def _wrench_stamped(types: Any, seconds: float, frame_id: str, force: ArrayLike,
                    torque: ArrayLike) -> Any:
    """``geometry_msgs/WrenchStamped`` of the bag's typestore."""
    vector = "geometry_msgs/msg/Vector3"
    wrench = types["geometry_msgs/msg/Wrench"](force=conv.make_point(types, force, vector),
                                               torque=conv.make_point(types, torque, vector))
    return types[WRENCH_STAMPED](header=conv.make_header(types, seconds, frame_id),
                                 wrench=wrench)


class DemonstrationRecorder:
    """One recording at a time; see the module docstring.

    Attributes
    ----------
    path : Path or None
        The bag of the current (or last) recording.
    error : str
        Why the last bag could not be written ("" when it was).
    """

    def __init__(self) -> None:
        self.path: Path | None = None
        self.error = ""
        self._samples: list[tuple[str, str, float, tuple[Any, ...]]] | None = None
        self._started_at = 0.0
        self._worker: threading.Thread | None = None

    @property
    def recording(self) -> bool:
        """A recording is running."""
        return self._samples is not None

    @property
    def writing(self) -> bool:
        """The last recording's bag is still being written."""
        return self._worker is not None and self._worker.is_alive()

    def start(self, directory: str | Path, name: str | None = None) -> Path:
        """Begin a recording into ``directory`` (created); returns the bag's path.

        Raises
        ------
        RuntimeError
            A recording is already running.
        FileExistsError
            A bag of that name exists.
        """
        if self.recording:
            raise RuntimeError(f"already recording into {self.path}")
        folder = Path(directory).expanduser()
        folder.mkdir(parents=True, exist_ok=True)
        now = time.time()
        stem = name or time.strftime("teleop_%Y%m%d_%H%M%S", time.localtime(now)) \
            + f"_{int(now * 1000) % 1000:03d}"
        path = folder / stem
        if path.exists():
            raise FileExistsError(f"{path} exists")
        self.path, self.error = path, ""
        self._started_at = now
        self._samples = []
        return path

    def joint_state(self, topic: str, seconds: float, names: Sequence[str],
                    positions: ArrayLike, velocities: ArrayLike | None = None,
                    efforts: ArrayLike | None = None) -> None:
        """Buffer a ``sensor_msgs/JointState`` (ignored when not recording)."""
        samples = self._samples
        if samples is not None:
            samples.append(("joint_state", topic, seconds, (
                tuple(names), np.array(positions, dtype=np.float64),
                None if velocities is None else np.array(velocities, dtype=np.float64),
                None if efforts is None else np.array(efforts, dtype=np.float64))))

    def pose(self, topic: str, seconds: float, frame_id: str, pose: ArrayLike) -> None:
        """Buffer a ``geometry_msgs/PoseStamped`` (x y z qx qy qz qw)."""
        samples = self._samples
        if samples is not None:
            samples.append(("pose", topic, seconds,
                            (frame_id, np.array(pose, dtype=np.float64))))

    def effort(self, topic: str, seconds: float, values: ArrayLike) -> None:
        """Buffer a ``std_msgs/Float64MultiArray`` (the coupling force on the master)."""
        samples = self._samples
        if samples is not None:
            samples.append(("effort", topic, seconds, (np.array(values, dtype=np.float64),)))

    def wrench(self, topic: str, seconds: float, frame_id: str, force: ArrayLike,
               torque: ArrayLike) -> None:
        """Buffer a ``geometry_msgs/WrenchStamped`` (the slave's contact)."""
        samples = self._samples
        if samples is not None:
            samples.append(("wrench", topic, seconds, (
                frame_id, np.array(force, dtype=np.float64),
                np.array(torque, dtype=np.float64))))

    def stop(self) -> tuple[Path, int]:
        """End the recording: the bag is written by a worker thread (:attr:`writing`).

        Returns
        -------
        tuple
            The bag's path and the number of samples in it.

        Raises
        ------
        RuntimeError
            No recording is running.
        """
        samples, self._samples = self._samples, None
        if samples is None or self.path is None:
            raise RuntimeError("not recording")
        stopped_at = time.time()
        self._worker = threading.Thread(
            target=self._write, args=(self.path, samples, self._started_at, stopped_at),
            name="teleop_recorder", daemon=True)
        self._worker.start()
        return self.path, len(samples)

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the last bag is written; True when it is (or none is being)."""
        worker = self._worker
        if worker is not None:
            worker.join(timeout)
        return not self.writing

    def _write(self, path: Path, samples: list[tuple[str, str, float, tuple[Any, ...]]],
               started_at: float, stopped_at: float) -> None:
        partial = path.parent / ".writing" / path.name
        try:
            partial.parent.mkdir(exist_ok=True)
            with bags.BagWriter(partial, overwrite=True) as bag:
                types = bag.types
                bag.write(MARKER_TOPIC, conv.BOOL, conv.make_bool(types, True), started_at)
                for kind, topic, seconds, payload in samples:
                    if kind == "joint_state":
                        msg = conv.make_joint_state(types, seconds, *payload)
                        bag.write(topic, conv.JOINT_STATE, msg, seconds)
                    elif kind == "pose":
                        msg = conv.make_pose_stamped(types, seconds, *payload)
                        bag.write(topic, conv.POSE_STAMPED, msg, seconds)
                    elif kind == "effort":
                        msg = conv.make_multi_array(types, payload[0])
                        bag.write(topic, conv.FLOAT64_MULTI_ARRAY, msg, seconds)
                    else:
                        msg = _wrench_stamped(types, seconds, *payload)
                        bag.write(topic, WRENCH_STAMPED, msg, seconds)
                bag.write(MARKER_TOPIC, conv.BOOL, conv.make_bool(types, False), stopped_at)
            partial.rename(path)
            with contextlib.suppress(OSError):  # another bag may be being written
                partial.parent.rmdir()
        except Exception as err:  # reported by the node; the control loop goes on
            self.error = f"{path}: {type(err).__name__}: {err}"
