"""The rule that chooses each joint's drive (motor, gear, coupling) for an arm from its URDF, so
that the paper's gains, tuned on a single link whose voltage -> acceleration gain is about 1, serve
on every joint (docs/parameters.md, "Drives for an arm from its URDF").

At low frequency a joint and its rotor move as one body, and a volt gives the link the torque
Km / (r R) (the armature at steady current, back-emf aside): the joint's voltage -> acceleration
gain is b(q) = M / (D_ii(q) + J / r^2) with M = Km / (r R). The rule picks M per joint and the
rotor inertia J = r^2 (M - mean D_ii), so that b = 1 at the middle of D_ii's range and M dwarfs its
variation and the other joints' pull; the same motor family elsewhere (Km = Kb, an electrical time
constant L / R, the back-emf per link rad/s Kb / r) as the paper's rig.
"""

from dataclasses import dataclass
from typing import Dict

import numpy as np

from .builders import build_robot, build_trajectory
from .config import Values
from .robot import RigidBody
from .trajectory import Trajectory
from .types import FloatArray

__all__ = [
    'GAIN_SPREAD',
    'HOLDING_SHARE',
    'ROTOR_SHARE',
    'COUPLING_SHARE',
    'DriveFamily',
    'size_drives',
    'reference_samples',
    'drives_for',
]

GAIN_SPREAD = 5.0  # M >= 5 (max D_ii - min D_ii): b stays within 1/(1 +- 0.1)
HOLDING_SHARE = 0.5  # the largest gravity torque takes at most half of u_max at the joint
ROTOR_SHARE = 2.0  # M >= 2 max D_ii: the rotor at least as heavy as the link it drives
COUPLING_SHARE = 5.0  # M >= 5 sum_j max |D_ij| (j != i): the other joints' pull is small beside M


@dataclass(frozen=True)
class DriveFamily:
    """What every joint's drive shares (the paper's rig's motor, by default)."""

    gear_ratio: float = 1.0 / 30.0  # r
    torque_constant: float = 0.1  # Km = Kb, N*m/A = V*s/rad
    electrical_time: float = 1.0e-3  # L / R, s
    rotor_damping: float = 2.0e-5  # B, N*m*s/rad
    coupling_frequency: float = 60.0  # Hz: sqrt(K / max D_ii) = 2 pi f


def size_drives(
    robot: RigidBody, q_samples: FloatArray, u_max: float, family: DriveFamily = DriveFamily()
) -> Dict[str, FloatArray]:
    """Per joint: the motor.* parameters and what they give (`gain_min`, `gain_max` of b over the
    sampled configurations, `holding_voltage` for the largest gravity torque among them).

    q_samples (samples, n): the configurations the arm visits (its reference, sampled)."""
    q_samples = np.atleast_2d(np.asarray(q_samples, dtype=float))
    inertias = np.array([robot.inertia(q) for q in q_samples])
    d_diag = np.diagonal(inertias, axis1=1, axis2=2)
    off_diagonal = np.abs(inertias).max(axis=0)
    np.fill_diagonal(off_diagonal, 0.0)
    g_max = np.max(np.abs([robot.gravity(q) for q in q_samples]), axis=0)
    lo, hi = d_diag.min(axis=0), d_diag.max(axis=0)
    m = np.maximum.reduce(
        [
            g_max / (HOLDING_SHARE * u_max),
            GAIN_SPREAD * (hi - lo),
            ROTOR_SHARE * hi,
            COUPLING_SHARE * off_diagonal.sum(axis=1),
        ]
    )
    r, km = family.gear_ratio, family.torque_constant
    resistance = km / (r * m)
    rotor_inertia = r**2 * (m - (lo + hi) / 2)
    gain = m / (d_diag + rotor_inertia / r**2)
    n = robot.n
    return {
        'stiffness': hi * (2 * np.pi * family.coupling_frequency) ** 2,
        'gear_ratio': np.full(n, r),
        'rotor_inertia': rotor_inertia,
        'rotor_damping': np.full(n, family.rotor_damping),
        'torque_constant': np.full(n, km),
        'back_emf_constant': np.full(n, km),
        'resistance': resistance,
        'inductance': resistance * family.electrical_time,
        'gain_min': gain.min(axis=0),
        'gain_max': gain.max(axis=0),
        'holding_voltage': g_max / m,
        'inertia_min': lo,
        'inertia_max': hi,
    }


def reference_samples(trajectory: Trajectory, h: float) -> FloatArray:
    """The configurations the reference visits: one of its longest periods, every h seconds."""
    period = max(j.fundamental_period for j in trajectory.joints) or h
    return trajectory.sample(np.arange(0.0, period, h))[0]


def drives_for(
    plant: Values, trajectory: Values, family: DriveFamily = DriveFamily()
) -> Dict[str, FloatArray]:
    """size_drives for a parameter file's robot over its reference (its plant and trajectory
    sections)."""
    return size_drives(
        build_robot(plant),
        reference_samples(build_trajectory(trajectory), plant['sample_period']),
        plant['u_max'],
        family,
    )
