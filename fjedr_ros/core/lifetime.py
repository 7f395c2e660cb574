"""A process that stops when the process that started it goes, without ROS.

A node's process outlived its launcher when the launcher was killed (SIGKILL, an ssh connection
that dropped) or stopped by a signal it did not handle: the nodes went on driving the rig, the
bridge and the emulator included, and spoiled later runs in the same domain. `ros2 run` forwards
no signal either. So a process started by fjedr-experiment (which sets FJEDR_PARENT_PID) or by
`ros2 run` asks the kernel for a SIGTERM when its parent goes (Linux PR_SET_PDEATHSIG): it then
stops as on any SIGTERM (a plant applies 0 V, the bridge sends STOP to the board, a recorder
closes its bag).
"""

import ctypes
import os
import signal
import sys
from pathlib import Path
from typing import Optional

__all__ = [
    'PARENT_PID',
    'started_by_ros2_run',
    'stop_with_the_parent',
]

PARENT_PID = 'FJEDR_PARENT_PID'  # set by the launcher for every process it starts
_PR_SET_PDEATHSIG = 1


def started_by_ros2_run(ppid: Optional[int] = None) -> bool:
    """True if this process's parent is a `ros2 run` wrapper (its command line: ros2 run ...)."""
    try:
        argv = Path(f'/proc/{ppid or os.getppid()}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return False
    words = [os.path.basename(a.decode(errors='replace')) for a in argv if a]
    return 'run' in words and any(w == 'ros2' for w in words[:2])


def _parent_is_the_launcher() -> bool:
    return os.environ.get(PARENT_PID, '') == str(os.getppid())


def stop_with_the_parent() -> bool:
    """Ask for a SIGTERM when the parent goes, if the parent is fjedr-experiment or ros2 run;
    True if asked. A parent that went before the request took is found at once: SIGTERM now."""
    if not sys.platform.startswith('linux'):
        return False
    launcher = os.environ.get(PARENT_PID, '')
    if not (launcher == str(os.getppid()) or started_by_ros2_run()):
        if launcher and os.getppid() == 1:  # the launcher is already gone (reparented to init)
            os.kill(os.getpid(), signal.SIGTERM)
            return True
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if not (_parent_is_the_launcher() or started_by_ros2_run()):
        os.kill(os.getpid(), signal.SIGTERM)
    return True
