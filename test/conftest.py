"""Shared fixtures: ``ros`` (a RosHarness per test: own context, domain id and executor)."""

pytest_plugins = ["lfd_ros.nodes.pytest_plugin"]
