"""The generator's ``/diagnostics`` message: its state, achieved rate and tick times."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

__all__ = ["generator_diagnostics"]


def generator_diagnostics(
    name: str,
    statistics: dict[str, float],
    target_rate_hz: float,
    mode: str,
    hold_reason: str,
    failed_ticks: int,
    nonfinite_count: int,
    model_name: str,
) -> DiagnosticArray:
    """One :class:`DiagnosticArray` with the generator's status (stamp left to the caller).

    Parameters
    ----------
    name : str
        Fully qualified node name (the status is ``lfd_ros: <name>``).
    statistics : dict
        :meth:`lfd_ros.control.tick_statistics.TickStatistics.summary`.
    target_rate_hz : float
        The configured rate.
    mode : str
        ``idle``, ``running``, ``done`` or ``stopped`` (the message while all is well).
    hold_reason : str
        Why the watchdog holds zero ("" while it does not): level WARN, and the message.
    failed_ticks : int
        Ticks that raised and were turned into a zero command.
    nonfinite_count : int
        NaN/inf results rejected; any makes the level ERROR.
    model_name : str
        The model's class name (``none`` before a model).

    Returns
    -------
    DiagnosticArray
        Keys ``achieved_rate_hz``, ``target_rate_hz``, ``tick_p50_us``, ``tick_p99_us``,
        ``tick_max_us``, ``tick_with_publish_p99_us``, ``delay_p50_ms``, ``delay_p99_ms``,
        ``speed_factor``, ``failed_ticks``, ``model``, ``nonfinite_rejected``.
    """
    status = DiagnosticStatus(name=f"lfd_ros: {name}", hardware_id="lfd_ros")
    if nonfinite_count:
        status.level, status.message = DiagnosticStatus.ERROR, "NaN/inf rejected"
    elif hold_reason:
        status.level, status.message = DiagnosticStatus.WARN, hold_reason
    else:
        status.level, status.message = DiagnosticStatus.OK, mode
    microseconds = {"tick_p50_us": "tick_p50_s", "tick_p99_us": "tick_p99_s",
                    "tick_max_us": "tick_max_s", "tick_with_publish_p99_us": "tick_total_p99_s"}
    status.values = [
        KeyValue(key="achieved_rate_hz", value=f"{statistics['achieved_rate_hz']:.1f}"),
        KeyValue(key="target_rate_hz", value=f"{target_rate_hz:.1f}"),
        *(KeyValue(key=key, value=f"{statistics[source] * 1e6:.1f}")
          for key, source in microseconds.items()),
        KeyValue(key="delay_p50_ms", value=f"{statistics['delay_p50_s'] * 1e3:.1f}"),
        KeyValue(key="delay_p99_ms", value=f"{statistics['delay_p99_s'] * 1e3:.1f}"),
        KeyValue(key="speed_factor", value=f"{statistics['speed_factor']:.2f}"),
        KeyValue(key="failed_ticks", value=str(failed_ticks)),
        KeyValue(key="model", value=model_name),
        KeyValue(key="nonfinite_rejected", value=str(nonfinite_count)),
    ]
    return DiagnosticArray(status=[status])
