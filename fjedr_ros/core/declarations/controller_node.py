"""Every controller node's own parameters, beside its plug-in's (core/controllers/)."""

from ..parameters import Param, Validation
from ..shared_params import (
    JOINT_NAMES,
    LOOP_RELIABILITY,
)

__all__ = [
    'STEP_DEADLINE',
    'ARRIVAL_LIMIT',
    'ADAPTATION_DURING_HOLD',
    'HOLD_RECOVERY',
    'CONTROLLER_NODE_PARAMS',
]

# every controller node's own, beside its plug-in's parameters
STEP_DEADLINE = Param(
    'step_deadline',
    'double',
    'The longest a controller step may take (wall clock) before its command is withheld: a late '
    "command is never sent, and the plant's command timeout brings 0 V (0: no deadline, as in "
    'lock-step, where the plant waits; the launcher sets the sample period in real time)',
    units='s',
    validation=Validation(ge=0.0, le=10.0),
    default=0.0,
)


ARRIVAL_LIMIT = Param(
    'arrival_limit',
    'double',
    'Real time: a joint state that reaches the node this much later than the quickest one did, '
    'or whose command is ready this much later than that, is stepped on but its command is not '
    'sent (it would reach the plant after the plant gave up waiting, and act on a state that is '
    'gone), and a pause this long between joint states is '
    "reported as a gap (0: none, as in lock-step; the launcher sets the plant's command_timeout "
    'in real time)',
    units='s',
    validation=Validation(ge=0.0, le=10.0),
    default=0.0,
)


ADAPTATION_DURING_HOLD = Param(
    'adaptation_during_hold',
    'string',
    'While the actuator holds 0 V instead of the commands (a stale command, strangers, a command '
    'not sent): freeze (no adaptation or integration over those intervals: an addition to the '
    "paper's laws, docs/hiccups.md), continue (the paper's laws as written), or auto (freeze in "
    'real time, which arrival_limit > 0 marks; continue in lock-step, so that its results are '
    "the batch simulator's)",
    validation=Validation(one_of=('auto', 'freeze', 'continue')),
    default='auto',
)


HOLD_RECOVERY = Param(
    'hold_recovery',
    'double',
    'With adaptation frozen during holds: how long after a hold the adaptation stays frozen, the '
    "error then being the hold's own transient, which the feedback settles (the FAT's PD part "
    'in about 0.4 s), not the plant\'s uncertainty (0: none)',
    units='s',
    validation=Validation(ge=0.0, le=10.0),
    default=0.5,
)

CONTROLLER_NODE_PARAMS = (
    JOINT_NAMES,
    STEP_DEADLINE,
    ARRIVAL_LIMIT,
    ADAPTATION_DURING_HOLD,
    HOLD_RECOVERY,
    LOOP_RELIABILITY,
)
