"""Learner node: fits a model (DMP, Cartesian DMP, SEDS, GMR …) from demonstration bags and
publishes it.

Parameters (defaults in ``config/learner.yaml``) describe one :class:`FitConfig` of the
shared pipeline (:mod:`lfd_ros.pipeline`, the same as ``lfd fit``): ``model_type`` and one
parameter per hyperparameter of :mod:`lfd_ros.models.registry` (``n_weights``,
``phase_stop_gain``, ``n_components``, ``objective`` …; a fit uses those of the chosen
type, the others are only range-checked). The node fits at start when ``bag_paths`` is set
and ``fit_on_start`` is true, and on every ``~/fit`` request (``std_srvs/Trigger``: success
with the fit summary as JSON, or failure with the reason). Fitting runs on a worker thread;
the executor keeps serving callbacks.

A JT-DS model needs the robot's kinematics: ``robot`` names a bundled robot or a URDF
file, or is ``robot_description`` — then the URDF is the newest one received on
``robot_description_topic`` (``std_msgs/String``, latched, as robot_state_publisher
publishes it), waited for up to :data:`DESCRIPTION_WAIT` s when a fit needs it.

The model is published on ``~/model`` (``std_msgs/String``, the model's JSON dict) with
reliable + transient-local QoS and depth 1, so a generator started later still gets it.
After it, the fit's summary (:meth:`FitResult.summary` as JSON: model, demonstrations,
``fit_time_s``, reproduction error …) is published on ``~/summary`` (``std_msgs/String``),
latched the same way.

``refit_on_recorded`` (e.g. ``/recorder/recorded``, the :mod:`lfd_ros.nodes.recorder`
node's announcements): each bag path received there is added to ``bag_paths`` (unless a
listed path or folder already holds it) and a fit runs again, the same way as ``~/fit``
(a path arriving during a fit: one more fit after it), so "teach, teach, teach, run" needs
no restart. With the recorder's bags ``split: marker`` and ``marker_topic:
/demonstration_active`` cut each bag at its markers.
"""

from __future__ import annotations

import dataclasses
import json
import threading
import warnings
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from std_msgs.msg import String
from std_srvs.srv import Trigger

from lfd_ros.data.preprocessing import Preprocessing
from lfd_ros.errors import LfdError
from lfd_ros.kinematics import is_urdf_text
from lfd_ros.kinematics.urdf import MAX_URDF_BYTES
from lfd_ros.models import registry
from lfd_ros.models.serialization import model_to_json
from lfd_ros.nodes.construction import destroyed_on_failure
from lfd_ros.nodes.parameters import Check, Spec, current_values, declare, in_range, one_of
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.pipeline import FitConfig, FitResult, fit

STRINGS = Parameter.Type.STRING_ARRAY
#: The ``robot`` that stands for the URDF received on ``robot_description_topic``.
FROM_TOPIC = "robot_description"
#: s a fit waits for a robot description that has not arrived yet.
DESCRIPTION_WAIT = 30.0
#: ``refit_on_recorded``: as the recorder's ``~/recorded`` (the last 10 bags, also to a
#: learner started later).
RECORDED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)


def model_specs() -> tuple[Spec, ...]:
    """``model_type`` and one parameter per hyperparameter of the registry (default,
    description and range from :func:`lfd_ros.models.registry.shared_hyperparameters`)."""
    names = registry.model_names()
    specs = [Spec("model_type", registry.DEFAULT_MODEL, " | ".join(names),
                  check=one_of(*names))]
    for hyperparameter in registry.shared_hyperparameters():
        specs.append(Spec(hyperparameter.name, hyperparameter.default, hyperparameter.help,
                          check=_check(hyperparameter)))
    return tuple(specs)


def _check(hyperparameter: registry.ResolvedHyperparameter) -> Check | None:
    if hyperparameter.choices:
        return one_of(*hyperparameter.choices)
    low, high = hyperparameter.lowest, hyperparameter.maximum
    if hyperparameter.kind in (int, float) and low is not None and high is not None:
        return in_range(low, high)
    return None


SPECS = (
    Spec("bag_paths", [], "bags (rosbag2 folders, .mcap, .db3, .bag) or folders of bags",
         list_type=STRINGS),
    Spec("topic", "", "topic to read ('' = /joint_states, else the first readable one)"),
    Spec("joints", [], "JointState joints to use, in order ([] = all)", list_type=STRINGS),
    Spec("dims", [], "dimensions to keep by name, e.g. [x, y] ([] = all)", list_type=STRINGS),
    Spec("parent_frame", "", "/tf: frame the pose is expressed in"),
    Spec("child_frame", "", "/tf: frame whose pose is learned"),
    Spec("split", "gap", "gap | marker | none: how a bag is cut into demonstrations",
         check=one_of("gap", "marker", "none")),
    Spec("max_gap", 0.5, "pause (s) that starts a new demonstration",
         check=in_range(0.0, 1e6, low_open=True)),
    Spec("marker_topic", "", "std_msgs/Bool start/stop topic for split=marker"),
    *(Spec(channel.parameter, channel.default_topic, channel.description)
      for channel in registry.shared_channels()),
    *model_specs(),
    Spec("resample_hz", 100.0, "resample demonstrations to this rate (0 = keep)",
         check=in_range(0.0, 1e5)),
    Spec("smooth_window_s", 0.1, "Savitzky-Golay window, s (0 = no smoothing)",
         check=in_range(0.0, 100.0)),
    Spec("trim_threshold", 0.01, "trim still start/end below this speed (0 = keep)",
         check=in_range(0.0, 1e6)),
    Spec("robot_description_topic", "/robot_description", "std_msgs/String topic of the "
         "URDF, used when robot is 'robot_description'", read_only=True),
    Spec("output_path", "", "also write the model JSON here ('' = only publish)"),
    Spec("fit_on_start", True, "fit at start when bag_paths is set"),
    Spec("refit_on_recorded", "", "std_msgs/String topic of recorded bag paths (e.g. "
         "/recorder/recorded): add each to bag_paths and fit again ('' = off)",
         read_only=True),
)


def config_from_parameters(values: dict[str, Any]) -> FitConfig:
    """The :class:`FitConfig` described by the learner's parameter values."""
    preprocessing = Preprocessing(
        resample_hz=values["resample_hz"] or None,
        smooth_window_s=values["smooth_window_s"] or None,
        trim_threshold=values["trim_threshold"] or None,
    )
    return FitConfig(
        bags=tuple(values["bag_paths"]),
        topic=values["topic"] or None,
        joints=tuple(values["joints"]) or None,
        dims=tuple(values["dims"]) or None,
        parent_frame=values["parent_frame"] or None,
        child_frame=values["child_frame"] or None,
        split=values["split"],
        max_gap=float(values["max_gap"]),
        marker_topic=values["marker_topic"] or None,
        channel_topics={c.name: values[c.parameter] for c in registry.shared_channels()},
        model=values["model_type"],
        hyperparameters={h.name: values[h.name] for h in registry.shared_hyperparameters()
                         if h.name in values},
        preprocessing=preprocessing,
        output=values["output_path"],
    )


#: s a node being destroyed waits for a fit under way.
FIT_JOIN_TIMEOUT = 120.0


class LearnerNode(Node):
    """Fits models from bags; see the module docstring for its interface."""

    @destroyed_on_failure
    def __init__(self, node_name: str = "learner", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare(
            self, SPECS, lambda v: config_from_parameters(v).validate(require_bags=False)
        )
        self._publisher = self.create_publisher(String, "~/model", MODEL_QOS)
        self._summary_publisher = self.create_publisher(String, "~/summary", MODEL_QOS)
        self._wake = self.create_guard_condition(self._refit_if_pending)
        self._busy = threading.Lock()
        #: A recorded bag arrived while a fit was running: fit again after it.
        self._refit_pending = False
        self.last_result: FitResult | None = None
        self.create_service(Trigger, "~/fit", self._on_fit)
        self._description: str | None = None
        self._description_ready = threading.Event()
        self._description_topic = self.resolve_topic_name(values["robot_description_topic"])
        self.create_subscription(String, self._description_topic, self._on_description,
                                 MODEL_QOS)
        if values["refit_on_recorded"]:
            self.create_subscription(String, values["refit_on_recorded"], self._on_recorded,
                                     RECORDED_QOS)
        if values["bag_paths"] and values["fit_on_start"]:
            self._start_fit(Future())

    @property
    def busy(self) -> bool:
        """True while a fit is running."""
        return self._busy.locked()

    def _on_description(self, msg: String) -> None:
        """A robot description (URDF text) for ``robot: robot_description``; the newest
        wins. One that is too large or not XML is refused with a log line."""
        size = len(msg.data.encode())
        if size > MAX_URDF_BYTES or not is_urdf_text(msg.data):
            problem = (f"{size} bytes, more than {MAX_URDF_BYTES}" if size > MAX_URDF_BYTES
                       else "not a URDF document (no XML)")
            self.get_logger().error(f"{self._description_topic}: refused: {problem}")
            return
        first = self._description is None
        self._description = msg.data
        self._description_ready.set()
        if first:
            self.get_logger().info(f"robot description received on {self._description_topic} "
                                   f"({size} bytes)")

    def _on_recorded(self, msg: String) -> None:
        """A bag path from ``refit_on_recorded``: into ``bag_paths``, then a fit."""
        path = msg.data.strip()
        if not path:
            return
        paths = list(current_values(self, SPECS)["bag_paths"])
        bag = Path(path).expanduser().resolve()
        held = any(Path(p).expanduser().resolve() in (bag, *bag.parents) for p in paths)
        if not held:
            result = self.set_parameters([Parameter("bag_paths", STRINGS, [*paths, path])])[0]
            if not result.successful:
                self.get_logger().error(f"recorded bag {path} refused: {result.reason}")
                return
        self.get_logger().info(f"recorded bag {path}: fitting again"
                               + ("" if not held else " (bag_paths already holds it)"))
        self._refit_pending = True
        self._refit_if_pending()

    def _refit_if_pending(self) -> None:
        """(Executor thread; also the wake after every fit.) Start the pending refit."""
        if self._refit_pending and self._start_fit(Future()):
            self._refit_pending = False

    def _config(self) -> FitConfig:
        """The fit's configuration; ``robot: robot_description`` replaced by the URDF
        received (waited for up to :data:`DESCRIPTION_WAIT` s)."""
        config = config_from_parameters(current_values(self, SPECS))
        uses_robot = any(h.name == "robot" for h in registry.get(config.model).hyperparameters)
        if not uses_robot or config.hyperparameters.get("robot") != FROM_TOPIC:
            return config
        if not self._description_ready.wait(DESCRIPTION_WAIT):
            raise LfdError(f"robot {FROM_TOPIC}: no robot description received on "
                           f"{self._description_topic} within {DESCRIPTION_WAIT:g} s (is "
                           "robot_state_publisher running?)")
        assert self._description is not None
        return dataclasses.replace(config, hyperparameters={
            **config.hyperparameters, "robot": self._description})

    def fit_now(self) -> tuple[bool, str]:
        """Fit with the current parameters and publish; ``(success, summary or reason)``.
        Runs in the calling thread."""
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                result = fit(self._config())
            for warning in caught:  # e.g. a cut bag read up to its last chunk
                self.get_logger().warning(f"{warning.category.__name__}: {warning.message}")
            text = model_to_json(result.model)
        except (LfdError, ValueError, OSError) as err:
            self.get_logger().error(f"fit failed: {err}")
            return False, str(err)
        except Exception as err:  # ~/fit is answered whatever a reader or a fit raises
            reason = f"{type(err).__name__}: {err}"
            self.get_logger().error(f"fit failed: {reason}")
            return False, reason
        self.last_result = result
        self._publisher.publish(String(data=text))
        details = result.summary()
        if details.get("converged") is False:
            self.get_logger().warning(f"the {details['model']} fit did not converge")
        summary = json.dumps(details)
        self._summary_publisher.publish(String(data=summary))
        self.get_logger().info(f"fitted and published on {self._publisher.topic_name}: {summary}")
        return True, summary

    def _start_fit(self, future: Future) -> bool:
        if not self._busy.acquire(blocking=False):
            return False

        def work() -> None:
            try:
                future.set_result(self.fit_now())
            finally:
                self._busy.release()
                try:
                    self._wake.trigger()  # resume a ~/fit call awaiting the result
                except Exception:  # the node was destroyed meanwhile: nobody awaits it
                    pass

        self._fit_thread = threading.Thread(target=work, name="lfd_fit", daemon=True)
        self._fit_thread.start()
        return True

    def stop_background(self) -> None:
        """Wait for a fit under way: it publishes and logs through this node, and
        destroying a node while another thread publishes or logs through it crashed rclpy
        (the harness calls this on every node before it destroys any)."""
        thread = getattr(self, "_fit_thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=FIT_JOIN_TIMEOUT)

    def destroy_node(self) -> None:
        """Wait for a fit under way (:meth:`stop_background`), then destroy the node."""
        self.stop_background()
        super().destroy_node()

    async def _on_fit(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        future: Future = Future()
        if not self._start_fit(future):
            response.success, response.message = False, "a fit is already running"
            return response
        response.success, response.message = await future
        return response


def main(args: list[str] | None = None) -> None:
    """Executable ``learner``."""
    from lfd_ros.nodes.runner import run

    run(LearnerNode, args)
