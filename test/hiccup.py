"""A hiccup of a node's process in a real-time run (the controller's, or the plant's own):
SIGSTOP, then SIGCONT, at a known instant of the plant's clock. One place for it, for
test_hiccups.py and bench/hiccups.py.

The pause is made when this process hears /clock pass `at`; what the system did is then judged
from the run's bag (the plant's own samples and stamps), not from when this process heard it.
"""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SINGLE_LINK = REPO / 'params' / 'single_link.yaml'


@dataclass
class PausedRun:
    returncode: int
    stdout: str
    stderr: str
    bag: Path
    paused_at: Optional[float]  # the plant time this process heard when it stopped the node
    paused_for: float  # s of wall clock between SIGSTOP and SIGCONT

    def run(self):
        """The bag as fjedr-report reads it (t, e, u, v, the run's health)."""
        from fjedr_ros.reports.experiment import read_run

        return read_run(self.bag)

    def summary(self) -> dict:
        return json.loads(self.stdout.strip().splitlines()[-1])


NODE_MODULES = {
    'controller': 'fjedr_ros.nodes.controller',
    'plant': 'fjedr_ros.nodes.plant_simulator',
}


def _node_pid(run_dir: Path, module: str) -> Optional[int]:
    """The process of node `module` of the run whose logs are in run_dir (its command line names
    the run's parameter file there)."""
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            words = Path('/proc', entry, 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        text = [w.decode(errors='replace') for w in words]
        if module in text and any(str(run_dir) in w for w in text):
            return int(entry)
    return None


def paused_run(
    out: Path,
    pause: float,
    scenario: str = 'nominal',
    at: float = 10.0,
    duration: float = 30.0,
    controller: str = 'fat',
    params: Sequence[Path] = (),
    options: Sequence[str] = (),
    env: Optional[dict] = None,
    stop: str = 'controller',
) -> PausedRun:
    """fjedr-experiment in real time, its node `stop` ('controller' or 'plant') stopped for
    `pause` s (0: not at all) once the plant's clock passes `at`."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    out = Path(out)
    cmd: List[str] = [
        sys.executable,
        '-m',
        'fjedr_ros.cli.experiment',
        '--timing',
        'realtime',
        '--controller',
        controller,
        '--scenario',
        scenario,
        '--duration',
        f'{duration:g}',
        '--json',
        '--out',
        str(out),
        '--params',
        str(SINGLE_LINK),
    ]
    for p in params:
        cmd += ['--params', str(p)]
    cmd += list(options)
    environment = {**os.environ, **(env or {})}
    owns_rclpy = not rclpy.ok()
    if owns_rclpy:
        rclpy.init()
    node = rclpy.create_node(f'fjedr_hiccup_{os.getpid()}')
    latest = [0.0]
    node.create_subscription(
        Clock,
        '/clock',
        lambda m: latest.__setitem__(0, m.clock.sec + m.clock.nanosec * 1e-9),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    run_dir = out.resolve() / 'logs' / f'{scenario}_{controller}'
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=environment,
        start_new_session=True,
    )
    paused_at, paused_for = None, 0.0
    try:
        while pause > 0 and proc.poll() is None and latest[0] < at:
            rclpy.spin_once(node, timeout_sec=0.01)
        pid = _node_pid(run_dir, NODE_MODULES[stop]) if pause > 0 else None
        if pid is not None and proc.poll() is None:
            paused_at = latest[0]
            stopped = time.monotonic()
            os.kill(pid, signal.SIGSTOP)
            try:
                time.sleep(pause)
            finally:
                os.kill(pid, signal.SIGCONT)
            paused_for = time.monotonic() - stopped
        stdout, stderr = proc.communicate(timeout=duration * 3 + 120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.communicate(timeout=60)
        node.destroy_node()
        if owns_rclpy:
            rclpy.try_shutdown()
    return PausedRun(
        proc.returncode,
        stdout,
        stderr,
        out / 'bags' / f'{scenario}_{controller}',
        paused_at,
        paused_for,
    )


def max_abs_error(run, start: float, end: float = float('inf')) -> float:
    """max |e| over start <= t <= end of a recorded run (every joint)."""
    inside = (run.t >= start - 1e-9) & (run.t <= end + 1e-9)
    return float(np.max(np.abs(run.e[inside])))
