"""A launch-free test harness: nodes in one rclpy executor, isolated per test.

Each :class:`RosHarness` has its own ``rclpy.Context`` and ROS domain id (from
:mod:`lfd_ros.nodes.domain`, on ``domain_coordinator``'s port scheme, so parallel test
processes never see each other's messages), one executor that spins every node of the
test, and waits on *conditions* (with generous timeouts) instead of sleeps:

>>> with RosHarness() as ros:                                        # doctest: +SKIP
...     sim = ros.add(SimRobotNode, parameter_overrides=[...])
...     generator = ros.add(GeneratorNode, parameter_overrides=[...])
...     assert ros.spin_until(lambda: generator.mode == "done", timeout=30)

As a pytest fixture: ``pytest_plugins = ["lfd_ros.nodes.pytest_plugin"]`` gives ``ros``
(:mod:`lfd_ros.nodes.pytest_plugin`; this module does not import pytest, so ``lfd demo``
and other production code can use it).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, TypeVar

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

from lfd_ros.nodes.domain import unique_domain_id

NodeT = TypeVar("NodeT", bound=Node)


class RosHarness:
    """One context, one domain, one executor; see the module docstring."""

    def __init__(self, domain_id: int | None = None) -> None:
        self._domain = None if domain_id is not None else unique_domain_id()
        self.domain_id = domain_id if domain_id is not None else self._domain.__enter__()
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Node] = []
        self._manager: Node | None = None  # change_state's client node

    def add(self, factory: Callable[..., NodeT], *args: Any, **kwargs: Any) -> NodeT:
        """Create a node in this harness's context and spin it with the others."""
        node = factory(*args, context=self.context, **kwargs)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def remove(self, node: Node) -> None:
        """Stop spinning ``node``, run its ``on_exit`` (if it has one) and destroy it, as
        when its process ends (e.g. to start it again)."""
        self.executor.remove_node(node)
        self.nodes.remove(node)
        shutdown = getattr(node, "on_exit", None)
        if callable(shutdown):
            shutdown()
        node.destroy_node()

    def node(self, name: str) -> Node:
        """A plain helper node (for test publishers, subscriptions and clients)."""
        return self.add(rclpy.create_node, name)

    def spin_until(self, condition: Callable[[], bool], timeout: float = 30.0) -> bool:
        """Spin until ``condition()`` is true (True) or ``timeout`` seconds pass (False)."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        """Spin for a while (to let something *not* happen, e.g. no command after stop)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_subscribers(self, publisher: Publisher, count: int = 1,
                             timeout: float = 30.0) -> bool:
        """Discovery: until ``publisher`` is matched by ``count`` subscriptions."""
        return self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def wait_for_publishers(self, subscription: Subscription, count: int = 1,
                            timeout: float = 30.0) -> bool:
        """Discovery: until ``subscription`` is matched by ``count`` publishers."""
        return self.spin_until(lambda: subscription.get_publisher_count() >= count, timeout)

    def call(self, node: Node, service_type: Any, name: str, request: Any = None,
             timeout: float = 30.0) -> Any:
        """Call a service from ``node`` and spin until the response (None on timeout)."""
        client = node.create_client(service_type, name)
        try:
            if not self.spin_until(client.service_is_ready, timeout):
                return None
            future = client.call_async(request if request is not None
                                       else service_type.Request())
            self.spin_until(future.done, timeout)
            return future.result() if future.done() else None
        finally:
            node.destroy_client(client)

    def change_state(self, node_name: str, transition: str, timeout: float = 30.0) -> bool | None:
        """Drive a lifecycle node as a lifecycle manager does: call its
        ``<node_name>/change_state`` service with the transition ``transition`` (its label:
        ``configure``, ``activate``, ``deactivate``, ``cleanup``, ``shutdown``).

        Returns
        -------
        bool or None
            Whether the transition succeeded; None when no answer came within ``timeout`` s.
        """
        if self._manager is None:
            self._manager = self.node("lifecycle_manager")
        response = self.call(self._manager, ChangeState, f"{node_name}/change_state",
                             ChangeState.Request(transition=Transition(label=transition)),
                             timeout)
        return None if response is None else bool(response.success)

    def shutdown(self) -> None:
        """Destroy the nodes, shut the context down and free the domain id."""
        for node in self.nodes:
            shutdown = getattr(node, "on_exit", None)
            if callable(shutdown) and self.context.ok():
                shutdown()
        # No thread may log or publish through any node while one is destroyed (rcl's
        # rosout publishers: a CI run crashed in rcl's node fini): every node's background
        # threads stop first, then the nodes go.
        for node in self.nodes:
            stop = getattr(node, "stop_background", None)
            if callable(stop):
                stop()
        # Each node leaves the executor before it is destroyed, and the executor goes last:
        # destroying a node an executor still holds (a shut-down one included) crashed the
        # process once in rclpy's destroy_node (a segmentation fault, CI under load).
        for node in self.nodes:
            self.executor.remove_node(node)  # no-op for one it does not hold
            node.destroy_node()
        self.executor.shutdown(timeout_sec=1.0)
        if self.context.ok():
            rclpy.shutdown(context=self.context)
        if self._domain is not None:
            self._domain.__exit__(None, None, None)

    def __enter__(self) -> RosHarness:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

