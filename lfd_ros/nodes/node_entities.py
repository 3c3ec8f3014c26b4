"""The ROS entities a node gained while a block ran, so they can be destroyed together.

A lifecycle node creates its publishers, subscriptions, services and timers when it is
configured and must release them on cleanup and shutdown. Rather than each part of the
node keeping a list of what it made, :class:`CreatedEntities` compares the node's entities
before and after the configuring code::

    with CreatedEntities(node) as created:
        build(node)          # create_publisher, create_subscription, create_timer …
    ...
    created.destroy()        # cleanup: everything build made, nothing else

What existed before the block (the parameter services, a lifecycle node's own services
and transition-event publisher) is never touched.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from rclpy.lifecycle.publisher import LifecyclePublisher
from rclpy.node import Node

__all__ = ["CreatedEntities"]

#: Node property listing one kind of entity → the Node method destroying one of them.
_KINDS = (("publishers", "destroy_publisher"), ("subscriptions", "destroy_subscription"),
          ("services", "destroy_service"), ("clients", "destroy_client"),
          ("timers", "destroy_timer"), ("guards", "destroy_guard_condition"))


class CreatedEntities:
    """The entities ``node`` gained inside the ``with`` block; see the module docstring.

    Attributes
    ----------
    entities : list of (entity, destroy) pairs
        What the block created, in creation order (empty before the block has ended).
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._before: set[int] = set()
        self.entities: list[tuple[Any, Callable[[Any], Any]]] = []

    def _current(self) -> Iterable[tuple[Any, Callable[[Any], Any]]]:
        node = self._node
        for listing, destroyer in _KINDS:
            for entity in getattr(node, listing):
                destroy = getattr(node, destroyer)
                if isinstance(entity, LifecyclePublisher):  # also leaves the managed set
                    destroy = node.destroy_lifecycle_publisher  # type: ignore[attr-defined]
                yield entity, destroy

    def __enter__(self) -> CreatedEntities:
        self._before = {id(entity) for entity, _ in self._current()}
        return self

    def __exit__(self, *exc: object) -> None:
        """Record what was created, also when the block raised (so it can be destroyed)."""
        self.entities = [(entity, destroy) for entity, destroy in self._current()
                         if id(entity) not in self._before]

    def destroy(self) -> list[str]:
        """Destroy the recorded entities, newest first; return a description of each that
        could not be destroyed (the others are destroyed regardless)."""
        failures = []
        for entity, destroy in reversed(self.entities):
            try:
                destroy(entity)
            except Exception as err:  # one that fails must not keep the others alive
                failures.append(f"{type(entity).__name__}: {type(err).__name__}: {err}")
        self.entities = []
        return failures
