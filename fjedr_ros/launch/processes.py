"""Node processes: started in their own process group, watched, stopped (INT, TERM, KILL)."""

import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, List, Mapping, Optional, Sequence

from ..core.lifetime import PARENT_PID

GRACE_SIGINT = 5.0
GRACE_SIGTERM = 3.0
GRACE_SIGKILL = 5.0


class LaunchError(RuntimeError):
    """The graph could not be run: a node died, or the graph did not connect."""


class Stopped(KeyboardInterrupt):
    """The launcher was told to stop (SIGINT, SIGTERM, SIGHUP): raised at its next wait, so that
    every `finally` on the way out stops the run's processes, as for a Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_stop_requested: List[int] = []


def stop_on_signals() -> None:
    """SIGINT, SIGTERM and SIGHUP (a Ctrl-C, a `timeout`, a `kill`, an ssh connection that drops)
    stop the launcher alike: its nodes are stopped, not left driving. The handler only takes note:
    raised from it, the exception can land inside rclpy's C++ (pybind11 turned one into a
    RuntimeError and the launcher died with its nodes running); the launcher's waits raise it
    (`raise_if_stopped`). A second signal while it stops them is ignored, so that the stop runs
    to its end."""

    def take_note(signum: int, frame: object) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, signal.SIG_IGN)
        _stop_requested.append(signum)

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, take_note)


def raise_if_stopped() -> None:
    """Stopped, once, if a signal asked for it (stop_on_signals); the waits of the stop that
    follows do not raise it again."""
    if _stop_requested:
        raise Stopped(_stop_requested.pop())


@dataclass
class NodeProcess:
    name: str
    process: subprocess.Popen
    log_path: Path

    def log_tail(self, lines: int = 20) -> str:
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace').splitlines()
        except OSError:
            return '(no log)'
        return '\n'.join(text[-lines:]) or '(empty log)'


def start_process(
    name: str, cmd: Sequence[str], log_path: Path, env: Mapping[str, str]
) -> NodeProcess:
    """Start `cmd` in a new session (its own process group, so a stop reaches its children), its
    output into `log_path`."""
    with open(log_path, 'w', encoding='utf-8') as log:
        proc = subprocess.Popen(
            list(cmd),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            # the child stops by itself if this process dies without stopping it (core/lifetime.py)
            env={**env, PARENT_PID: str(os.getpid())},
            start_new_session=True,
        )
    return NodeProcess(name, proc, log_path)


def cpu_seconds(pid: int) -> Optional[float]:
    """User + system CPU time of a process so far (Linux /proc), or None without /proc."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None


def cpu_snapshot(processes: Iterable[NodeProcess]) -> Dict[str, Optional[float]]:
    return {p.name: cpu_seconds(p.process.pid) for p in processes}


def check_alive(processes: Iterable[NodeProcess], what: str) -> None:
    """Raise LaunchError naming the first process that exited, with the end of its log."""
    for p in processes:
        code = p.process.poll()
        if code is not None:
            raise LaunchError(
                f'node {p.name} exited with status {code} during {what}; '
                f'the end of its log ({p.log_path}):\n{p.log_tail()}'
            )


def stop_processes(processes: List[NodeProcess], sigint_grace: float = GRACE_SIGINT) -> None:
    """SIGINT, then SIGTERM, then SIGKILL, each after a grace period; every process is reaped."""
    for sig, grace in (
        (signal.SIGINT, sigint_grace),
        (signal.SIGTERM, GRACE_SIGTERM),
        (signal.SIGKILL, GRACE_SIGKILL),
    ):
        alive = [p for p in processes if p.process.poll() is None]
        if not alive:
            return
        for p in alive:
            try:
                os.killpg(p.process.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and any(p.process.poll() is None for p in alive):
            time.sleep(0.05)


def process_state(pid: int) -> str:
    """The state letter Linux gives process `pid` ('Z': a zombie), 'gone' when there is none."""
    try:
        with open(f'/proc/{pid}/stat', encoding='utf-8') as f:
            return f.read().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return 'gone'


def processes_naming(text: str) -> List[tuple]:
    """(pid, command line) of every live process whose command line holds `text`: a run's nodes
    and its board name the run's folder, so what a killed run left is found by it."""
    found = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                words = f.read().split(b'\0')
        except OSError:
            continue
        if process_state(int(entry)) not in ('Z', 'gone') and any(
            text.encode() in w for w in words
        ):
            found.append((int(entry), b' '.join(words)[:120].decode(errors='replace')))
    return found
