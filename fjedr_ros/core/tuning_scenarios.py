"""The scenarios controllers are tuned on and judged on, and the sensor they are seen through
(tuning.py says how they are used).
"""

from dataclasses import dataclass
from typing import Any, Dict, Optional, Tuple

import numpy as np

from .config import METRICS_NODE, PLANT_NODE, ExperimentConfig
from .types import FloatArray

__all__ = [
    'Scenario',
    'COUNT',
    'RIG_SENSOR',
    'JITTER_SHARE',
    'JITTER',
    'PLANT_SPREAD',
    'TUNING_SET',
    'HELD_OUT',
    'scenario_config',
    'jitter',
    'plant_draws',
]


# The emulated rig's sensor (params/rig.yaml's calibration, params/rig_emulator.yaml's ADC): a
# 340-degree potentiometer on a 12-bit ADC (0.0014487 rad a count), noise of half a count
# (standard deviation), and the bridge's filtered differentiation at 20 Hz
COUNT = 0.0014487  # rad
RIG_SENSOR = {
    'sensor.position_resolution': COUNT,
    'sensor.position_noise': 0.5 * COUNT,
    'sensor.velocity': 'filtered',
    'sensor.velocity_cutoff': 20.0,
}


@dataclass(frozen=True)
class Scenario:
    """A step disturbance (`volts` 0: none) at `entry` ('command': added to the command before the
    limiter, the paper's; 'armature': after it) and a window. `plants`: that many plants with
    their parameters drawn (relative spread `spread` per varied parameter) from `seed`; 0: the
    file's. `quiet`: an interval [start, end) with no disturbance yet over which the applied
    voltage's jitter is measured. `sensor`: the plant's sensor parameters the scenario is seen
    through (empty: the file's)."""

    name: str
    volts: float
    time: float
    duration: float
    window: Tuple[float, float]
    plants: int = 0
    spread: Tuple[Tuple[str, float], ...] = ()
    seed: int = 0
    entry: str = 'command'
    quiet: Optional[Tuple[float, float]] = None
    sensor: Tuple[Tuple[str, Any], ...] = tuple(RIG_SENSOR.items())

    @property
    def runs(self) -> int:
        """Runs per member: one per plant."""
        return max(1, self.plants)


# The most a member's applied voltage may change from sample to sample over a quiet interval (RMS),
# as a share of the actuator's u_max: a tenth, so that the sensor's noise, amplified by the gains,
# takes a small part of the +-u_max range and leaves the rest to tracking and to rejecting
# (docs/tuning.md: the shipped gains' and the tuned ones')
JITTER_SHARE = 0.1

PLANT_SPREAD = (
    ('motor.resistance', 0.2),
    ('robot.link_inertia', 0.2),
    ('robot.link_mgl', 0.2),
    ('motor.stiffness', 0.3),
)
# tuned on other steps, at other times and entries and on other plants than the held-out ones
TUNING_SET = (
    Scenario('40 V step at 10 s', 40.0, 10.0, 25.0, (10.0, 25.0), quiet=(2.0, 10.0)),
    Scenario('6 V step at the armature at 5 s', 6.0, 5.0, 15.0, (5.0, 15.0), entry='armature'),
    Scenario(
        '30 V step at 8 s, 3 plants (R, J_l, mgl +-20 %, K +-30 %)',
        30.0,
        8.0,
        20.0,
        (8.0, 20.0),
        plants=3,
        spread=PLANT_SPREAD,
        seed=2,
    ),
)
HELD_OUT = (
    Scenario("the paper's 60 V step at 15 s", 60.0, 15.0, 30.0, (15.0, 30.0)),
    Scenario('no disturbance', 0.0, 15.0, 30.0, (15.0, 30.0)),
    Scenario('80 V step at 20 s', 80.0, 20.0, 30.0, (20.0, 30.0)),
    Scenario(
        '60 V step, 100 plants (R, J_l, mgl +-20 %, K +-30 %)',
        60.0,
        15.0,
        30.0,
        (15.0, 30.0),
        plants=100,
        spread=PLANT_SPREAD,
        seed=1,
    ),
)


def scenario_config(base: ExperimentConfig, scenario: Scenario) -> ExperimentConfig:
    plant = {
        **dict(scenario.sensor),
        'disturbance.kind': 'step' if scenario.volts else 'none',
        'disturbance.entry': scenario.entry,
        'disturbance.amplitude': [float(scenario.volts)],
        'disturbance.time': [float(scenario.time)],
    }
    window = {'window_start': scenario.window[0], 'window_end': scenario.window[1]}
    return base.with_overrides({PLANT_NODE: plant, METRICS_NODE: window}, scenario.name)


def jitter(v: FloatArray, t: FloatArray, interval: Tuple[float, float]) -> FloatArray:
    """Per joint (a batch's run): the RMS of the applied voltage's change from sample to sample
    over `interval`, start <= t < end (V): what the sensor's noise, amplified by the gains, puts
    on the motor; the end is left out, so that a step that comes then is not in it. v is
    (samples, joints), sampled at t."""
    inside = (t >= interval[0] - 1e-9) & (t < interval[1] - 1e-9)
    return np.sqrt(np.mean(np.diff(v[inside], axis=0) ** 2, axis=0))


JITTER = 'jitter'  # the key evaluate gives a scenario's jitter under


def plant_draws(base: ExperimentConfig, scenario: Scenario) -> Dict[str, FloatArray]:
    """The scenario's plants: each varied parameter uniform within +-spread of the file's."""
    rng = np.random.default_rng(scenario.seed)
    plant = base.nodes[PLANT_NODE]
    return {
        name: float(np.asarray(plant[name], dtype=float)[0])
        * rng.uniform(1.0 - spread, 1.0 + spread, scenario.plants)
        for name, spread in scenario.spread
    }
