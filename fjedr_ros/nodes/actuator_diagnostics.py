"""What an actuator node says on /diagnostics: its problems (stale or rejected commands,
strangers on its command topics), their level, and its counters."""

from typing import TYPE_CHECKING, Any, Dict, List, Tuple

from diagnostic_msgs.msg import DiagnosticStatus

from .actuator_sources import recheck_strangers

if TYPE_CHECKING:
    from .actuator_node import ActuatorNode

__all__ = ['actuator_diagnostics']


def actuator_diagnostics(node: 'ActuatorNode') -> Tuple[List[str], bytes, Dict[str, Any]]:
    """(problems, level, values) of an actuator node, for its /diagnostics."""
    problems = []
    if node.timed_out:
        problems.append(f'no valid command for {node.gate.timeout:g} s: holding 0 V')
    if node.rejections:
        problems.append(f'{sum(node.rejections.values())} command(s) rejected')
    if node.gate.beyond_limit_count:
        problems.append(
            f'{node.gate.beyond_limit_count} command(s) beyond the command limit '
            f'of {node.gate.command_limit:g} V (the largest '
            f'{node.gate.largest_beyond_limit:g} V)'
        )
    problems += node.publishers_watch.problems()
    recheck_strangers(node)
    problems += [
        f'{cause} on {topic}: not among command_sources; holding 0 V'
        for topic, cause in node.foreign.items()
    ]
    values = {
        'sample': node.k,
        'time': f'{node.k * node.h:.3f}',
        'late_samples': node.late_steps,
        'samples_without_command': node.no_command_steps,
        'stale_command_episodes': node.stale_episodes,
        'timed_out': node.timed_out,
        'rejected_non_finite': node.rejections['non_finite'],
        'commands_beyond_limit': node.gate.beyond_limit_count,
        'rejected_malformed': node.rejections['malformed'],
        'commands_from_strangers_not_applied': node.foreign_commands,
        'commands_late_on_their_way_not_applied': node.late_commands,
        'command_sources': ', '.join(node.sources.allowed) or '(any node)',
    }
    level = (
        DiagnosticStatus.ERROR
        if node.foreign
        else DiagnosticStatus.WARN
        if problems
        else DiagnosticStatus.OK
    )
    return problems, level, values
