"""Options several commands share (--controller, --reference): a parser's piece, not a command.
Commands import it; it imports no command."""

from typing import Any, Optional, Sequence, Tuple

from ..core.controllers.plugin import PAPER_KINDS, controller_plugin, parse_kinds

CONTROLLER_HELP = (
    'a registered controller (dafc, fat, pd, pid, or a plug-in\'s); repeat it or separate names '
    'with commas for several; "all": every registered one; "both": dafc and fat'
)


def add_controller_arguments(parser: Any, default: Optional[str], reference: bool = False) -> None:
    """--controller (repeatable, comma-separated; `default` says what none means, None: no such
    option) and, for the commands that print Table 1, --reference; controller_kinds() and
    reference_kind() check what they got."""
    if default is not None:
        parser.add_argument(
            '--controller',
            action='append',
            metavar='NAME',
            help=f'{CONTROLLER_HELP} (default: {default})',
        )
    if reference:
        parser.add_argument(
            '--reference',
            default='dafc',
            metavar='NAME',
            help='the controller the improvement columns are measured against (default: dafc, '
            'as the paper)',
        )


def controller_kinds(
    words: Optional[Sequence[str]], default: Optional[Tuple[str, ...]] = None
) -> Optional[Tuple[str, ...]]:
    """The --controller words as checked kinds ('both': the paper's two); `default` when none
    was given. Raises ParameterError naming --controller and the registered kinds."""
    if not words:
        return default
    return parse_kinds([','.join(PAPER_KINDS) if w == 'both' else w for w in words])


def reference_kind(name: str) -> str:
    """The --reference controller, checked (it need not be among the runs: then no improvement
    column)."""
    return controller_plugin(name, '--reference').kind
