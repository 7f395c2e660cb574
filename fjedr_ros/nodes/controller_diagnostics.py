"""What a controller node says on /diagnostics: its latest fault or gap since the last report,
its level, and its counters (late states, answers ready too late, gaps, held intervals)."""

from typing import TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

if TYPE_CHECKING:
    from .controller import ControllerNode

__all__ = ['controller_status']


def controller_status(node: 'ControllerNode') -> DiagnosticStatus:
    """The node's status for /diagnostics, from what happened since its last report."""
    status = DiagnosticStatus(name=f'{node.get_name()}: controller', hardware_id=node.kind)
    if node.fault_since_report is not None:
        t, problem = node.fault_since_report
        status.level = DiagnosticStatus.ERROR
        status.message = f'{node.kind}: {problem} (t = {t:g} s); no command sent for it'
    else:
        status.level = DiagnosticStatus.OK
        doing = 'stepping' if node.last_stamp is not None else 'waiting'
        status.message = f'{node.kind}: {doing}'
    if node.last_gap is not None and status.level == DiagnosticStatus.OK:
        status.level = DiagnosticStatus.WARN
        status.message = f'{node.kind}: {node.last_gap.describe()}'
    counters = {
        'kind': node.kind,
        'faulted samples': sum(node.faults.values()),
        'late samples not answered': node.arrivals.late_samples,
        'answers ready too late': node.arrivals.late_answers,
        'gaps between samples': node.arrivals.gaps,
        'longest gap (s)': f'{node.arrivals.longest_gap_s:.3f}',
        'held intervals not adapted over': node.holds.held_intervals,
    }
    counters.update({f'fault: {k}': v for k, v in sorted(node.faults.items())})
    status.values = [KeyValue(key=k, value=str(v)) for k, v in counters.items()]
    return status
