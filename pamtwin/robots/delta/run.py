"""What a Delta run records beside any robot's (:func:`pamtwin.robot.run.run_robot_scenario` asks for it):
the plate topic (:class:`pamtwin.robots.delta.log.DeltaTopics`) and the Delta's metrics."""
from __future__ import annotations

from pamtwin.robots.delta.log import DeltaTopics
from pamtwin.robots.delta.metrics import DeltaMetrics, DeltaRecorder, delta_metrics, format_delta_metrics


class DeltaTask:
    """The sinks and the summary of a Delta session's run (:class:`pamtwin.run.session.Session`)."""

    def __init__(self, s):
        self.s = s
        self.rec = DeltaRecorder(s.twin, s.driver)

    def sinks(self, writer) -> list:
        return ([DeltaTopics(writer, self.s.twin, self.s.driver)] if writer is not None else []) + [self.rec]

    def summary(self) -> dict:
        return delta_metrics(self.rec.arrays(), self.s.extra["path"], self.s.params.gas.atmospheric_pa).as_dict()


def format_summary(summary: dict) -> str:
    """The Delta's metrics of a run's summary, as ``pamtwin run`` prints them."""
    return format_delta_metrics(DeltaMetrics(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in summary.items()
                                                if k in DeltaMetrics.__dataclass_fields__}))
