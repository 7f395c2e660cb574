"""The closed loop with its controller stopped for a while, without ROS: a model of a hiccup.

In real time a controller's process can stop (a pause of the machine, SIGSTOP in the tests): the
plant then holds 0 V once its command timeout passes, and the controller, when it runs again,
has missed those samples. Here the controller takes no step over [start, start + seconds); the
plant holds its last command for `timeout`, then 0 V (`FJEDRPlant.advance_at_zero_volts`). With
`freeze`, the controller is told of the held interval (`controllers.base.hold_adaptation`) and of
the `recovery` after it, as the controller node does (core/holds.py). bench/hiccups.py sets this
model beside real processes stopped the same way.
"""

from typing import Tuple

import numpy as np

from .builders import build_controller, build_plant, build_sensor, build_trajectory, initial_state
from .config import PLANT_NODE, TRAJECTORY_NODE, ExperimentConfig
from .controllers.base import hold_adaptation
from .trajectory import Reference

__all__ = [
    'paused_loop',
]


def paused_loop(
    config: ExperimentConfig,
    kind: str,
    start: float,
    seconds: float,
    freeze: bool,
    recovery: float = 0.0,
    duration: float = 30.0,
) -> Tuple[np.ndarray, np.ndarray]:
    """(t, e) of the closed loop whose controller takes no step in [start, start + seconds)."""
    p = config.nodes[PLANT_NODE]
    plant, sensor = build_plant(p), build_sensor(p)
    trajectory = build_trajectory(config.nodes[TRAJECTORY_NODE])
    controller = build_controller(kind, config.controller_params(kind), trajectory)
    h, timeout = p['sample_period'], p['command_timeout']
    steps = int(round(duration / h))
    t = np.arange(steps + 1) * h
    q_d, qd_d, qdd_d = trajectory.sample(t)
    x = initial_state(plant, p)
    sensor.reset()
    controller.reset()
    first, last = int(round(start / h)), int(round((start + seconds) / h))
    e = np.empty((steps + 1, plant.n))
    u = np.zeros(plant.n)
    previous = None
    recover_until = -1
    for k in range(steps + 1):
        measurement = sensor.measure(x, h if k else 0.0)
        e[k] = q_d[k] - x[: plant.n]
        stopped = first <= k < last
        if not stopped:
            if freeze and previous is not None and (k - previous > 1 or k <= recover_until):
                hold_adaptation(controller)
                if k - previous > 1:
                    recover_until = k + int(round(recovery / h))
            dt = 0.0 if previous is None else (k - previous) * h
            u = controller.step(float(t[k]), dt, Reference(q_d[k], qd_d[k], qdd_d[k]), measurement)
            previous = k
        if k == steps:
            break
        if stopped and (k - first + 1) * h > timeout + 1e-9:
            x = plant.advance_at_zero_volts(float(t[k]), x, h)
        else:
            x = plant.advance(float(t[k]), x, u, h)
    return t, e
