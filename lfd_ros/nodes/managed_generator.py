"""The generator as a managed (lifecycle) node, as ros2_control controllers and Nav2 servers
are: a lifecycle manager (or ``ros2 lifecycle set``) brings it up and down.

The ROS 2 node lifecycle (design.ros2.org/articles/node_lifecycle.html), with what each
transition does here:

==============  ==========================  ====================================================
transition      from → to                   the generator
==============  ==========================  ====================================================
(construction)  → unconfigured              declares the parameters (only ``rate_hz`` is
                                            checked now: the loop's period needs it)
configure       unconfigured → inactive     checks every parameter, creates the state input,
                                            publishers, subscriptions, services and timers,
                                            loads ``model_file``; any failure: FAILURE with the
                                            reason logged, everything made released, still
                                            unconfigured
activate        inactive → active           the command publishers open; the generator starts
                                            from the robot's current state (at once when a
                                            model and a fresh state are there, else as soon as
                                            they are; ``autostart`` false: on ``~/start``)
deactivate      active → inactive           zero is commanded (velocity outputs zero, position
                                            outputs hold, a holding trajectory), then the
                                            command publishers close and the loop stops
cleanup         inactive → unconfigured     everything ``configure`` made is destroyed, the
                                            model dropped
shutdown        any → finalized             zero first when active, then as cleanup
error           (a transition raised)       zero when active, as cleanup, → unconfigured
==============  ==========================  ====================================================

Before ``activate`` and after ``deactivate`` nothing is commanded: the control tick does
nothing, ``~/start`` is refused, and the command publishers are lifecycle publishers, which
do not send while the node is not active. The model may arrive (``model_topic``) at any
time after ``configure`` and is vetted as in the plain generator; markers are published
for it while inactive, commands are not. Ctrl-C / SIGTERM on the ``managed_generator``
executable run the shutdown transition (zero first) before the process exits.

The plain :class:`~lfd_ros.nodes.generator.GeneratorNode` (executable ``generator``) stays
for stacks without a lifecycle manager: it is configured and active from its start.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from lfd_ros.errors import LfdError
from lfd_ros.nodes.construction import destroyed_on_failure
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.generator_parameters import SPECS, validate
from lfd_ros.nodes.node_entities import CreatedEntities
from lfd_ros.nodes.parameters import check_values

__all__ = ["ManagedGeneratorNode", "main"]

Transition = Callable[["ManagedGeneratorNode", LifecycleState], TransitionCallbackReturn]


def _transition(callback: Transition) -> Transition:
    """A transition callback that logs what it raises and returns ERROR (rclpy would turn
    the exception into ERROR without a word)."""

    @functools.wraps(callback)
    def logged(self: ManagedGeneratorNode, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            return callback(self, state)
        except Exception as err:
            self.get_logger().error(f"{callback.__name__.removeprefix('on_')} failed: "
                                    f"{type(err).__name__}: {err}")
            return TransitionCallbackReturn.ERROR

    return logged


class ManagedGeneratorNode(GeneratorNode, LifecycleNode):
    """:class:`GeneratorNode` under the ROS 2 node lifecycle; see the module docstring.

    Public state: that of :class:`GeneratorNode`, ``mode`` also ``unconfigured``,
    ``inactive`` or ``finalized`` (its lifecycle state when not active), and
    ``lifecycle_state`` (the state machine's label: ``unconfigured``, ``inactive``,
    ``active``, ``finalized``).
    """

    @destroyed_on_failure
    def __init__(self, node_name: str = "generator", **kwargs: Any) -> None:
        LifecycleNode.__init__(self, node_name, **kwargs)
        try:
            self._declare_parameters(check=False)  # configure checks them
        except Exception:
            self.destroy_node()  # a half-made node must not linger in its context
            raise
        self._active = False
        self.mode = "unconfigured"
        self._created = CreatedEntities(self)

    def destroy_node(self) -> None:
        """Destroy the lifecycle state machine, then the node. rclpy's ``LifecycleNode``
        leaves its state machine (and the rcl services it holds) alive otherwise; in a
        process that then makes another context, a service client there never got its
        response from a node of the same name in another process (reproduced with rclpy's
        own ``LifecycleNode``; ``test/test_managed_generator.py`` runs into it)."""
        try:
            self._state_machine.destroy_when_not_in_use()
        except Exception as err:  # destroying the node must go on
            self.get_logger().warning(f"could not destroy the lifecycle state machine: {err}")
        super().destroy_node()

    @property
    def lifecycle_state(self) -> str:
        """The lifecycle state's label (``unconfigured``, ``inactive``, ``active`` …)."""
        return str(self._state_machine.current_state[1])

    @_transition
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Check the parameters, create the inputs and outputs, load ``model_file``."""
        try:
            self._on_parameters_set([])  # the values now, as _build reads them
            check_values(SPECS, self._values, validate)
            with self._created:
                self._build()
        except (LfdError, ValueError) as err:
            self.get_logger().error(f"configure failed: {err}")
            self._release()
            return TransitionCallbackReturn.FAILURE
        self.mode = "inactive"
        self.get_logger().info("configured: inactive, nothing is commanded until activate")
        return TransitionCallbackReturn.SUCCESS

    @_transition
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the command publishers and start from the current state."""
        result = LifecycleNode.on_activate(self, state)  # the lifecycle publishers
        if result != TransitionCallbackReturn.SUCCESS:
            return result
        self._active, self.mode = True, "idle"
        if not self._autostart:
            self.get_logger().info("active: ~/start begins the motion")
            return TransitionCallbackReturn.SUCCESS
        started, reason = self._begin()
        self.get_logger().info("active: started from the current state" if started else
                               f"active: starting as soon as possible ({reason})")
        return TransitionCallbackReturn.SUCCESS

    @_transition
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Command zero, then close the command publishers; the loop stops."""
        self._stop_commanding()
        self.get_logger().info("deactivated: zero commanded, inactive")
        return LifecycleNode.on_deactivate(self, state)

    @_transition
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Destroy what configure made; drop the model."""
        self._release()
        return TransitionCallbackReturn.SUCCESS

    @_transition
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Zero first when active, then release everything."""
        self._stop_commanding()
        self._release()
        self.mode = "finalized"
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition failed with an error: zero when active, release, → unconfigured."""
        try:
            self._stop_commanding()
        finally:
            self._release()
        return TransitionCallbackReturn.SUCCESS

    def _stop_commanding(self) -> None:
        """Zero on every output (when active), and command nothing from now on."""
        if self._active:
            self.stop()
        self._active = False
        if self.mode not in ("unconfigured", "finalized"):
            self.mode = "inactive"

    def _release(self) -> None:
        """Destroy the state reader and every entity configure made (once the commands sent
        are delivered); forget the model."""
        self._deliver_commands()
        if self._state is not None:
            self._state.close()
            self._state = None
        self._close_workers()  # the model intake's receiver process among them
        for failure in self._created.destroy():
            self.get_logger().error(f"cleanup: could not destroy {failure}")
        self._timer = self._trajectory = self._markers = self._outputs = None
        self.model = self._control = self._extract = None
        self.watchdog_active, self.hold_reason, self._hold_status = False, "", ""
        self._active, self.mode = False, "unconfigured"

    def on_exit(self) -> None:
        """The shutdown transition (zero first when active), from whatever primary state the
        node is in (called by the executable and the test harness before destroying it)."""
        if self.lifecycle_state in ("finalized", "unknown"):
            return
        try:
            self.trigger_shutdown()
        except Exception as err:  # not in a primary state: zero at least
            self.get_logger().error(f"shutdown transition failed ({err}): commanding zero")
            GeneratorNode.on_exit(self)


def main(args: list[str] | None = None) -> None:
    """Executable ``managed_generator``."""
    from lfd_ros.nodes.runner import run

    run(ManagedGeneratorNode, args, deadline_tick=True)
