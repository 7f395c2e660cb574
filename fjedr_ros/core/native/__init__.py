"""An arm's control period compiled (arm_period.cpp): the ETDRK4 steps of FJEDRPlant._integrate
with Pinocchio's ABA in C++, one call per period instead of a Python call per stage.

The library is built with the system's C++ compiler against the headers Pinocchio was installed
with, the first time an arm needs it, and kept in a cache keyed by the source, the flags and the
Pinocchio (build.py). Where it cannot be built (no compiler, no headers), or FJEDR_NATIVE=0, the
plant keeps the Python path, which gives the same states to rounding (test_native.py);
`FJEDRPlant.integrator` says which and why. `python -m fjedr_ros.core.native` builds it ahead
(make test and make check do).
"""

import ctypes
import os
import weakref
from typing import Any, List, Optional, Tuple

import numpy as np

from ..errors import NativeBuildError
from ..types import FloatArray, Vector
from .build import build

__all__ = ['NativeArm', 'CompiledPeriod', 'compiled_period', 'load', 'wanted']

_P = ctypes.c_void_p
_loaded: Optional[ctypes.CDLL] = None
_failure: Optional[str] = None


def wanted() -> bool:
    """False where FJEDR_NATIVE=0: the Python path everywhere (a comparison, a machine without a
    compiler that should not try)."""
    return os.environ.get('FJEDR_NATIVE', '1') != '0'


def load() -> ctypes.CDLL:
    """The built library (building it first if need be), or NativeBuildError with the reason;
    a failure is remembered, so a process tries once."""
    global _loaded, _failure
    if _loaded is not None:
        return _loaded
    if _failure is not None:
        raise NativeBuildError(_failure)
    try:
        lib = ctypes.CDLL(str(build()))
    except (NativeBuildError, OSError) as exc:
        _failure = str(exc)
        raise NativeBuildError(_failure) from None
    lib.fjedr_arm_new.restype = _P
    text, count = ctypes.c_char_p, ctypes.c_int
    lib.fjedr_arm_new.argtypes = [text, count, _P, _P, _P, _P, _P, text, count]
    lib.fjedr_arm_free.argtypes = [_P]
    lib.fjedr_arm_free.restype = None
    lib.fjedr_arm_accelerations.argtypes = [_P] * 5
    lib.fjedr_arm_accelerations.restype = None
    lib.fjedr_arm_advance.argtypes = [_P, _P, _P, _P, ctypes.c_int, _P]
    lib.fjedr_arm_advance.restype = None
    lib.fjedr_arm_advance_within.argtypes = [_P, _P, _P, _P, ctypes.c_int, _P, _P, _P]
    lib.fjedr_arm_advance_within.restype = ctypes.c_int
    _loaded = lib
    return lib


def _doubles(x: Vector, n: int, name: str) -> FloatArray:
    out = np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n,)))
    if not np.isfinite(out).all():
        raise ValueError(f'{name} must be finite')
    return out


class NativeArm:
    """One URDF robot's model and drive constants in the compiled library."""

    def __init__(
        self,
        model: Any,
        velocity_index: Vector,
        stiffness: Vector,
        gear_ratio: Vector,
        link_friction: Vector,
        inductance: Vector,
    ) -> None:
        """`model`: the robot's pin.Model; `velocity_index[i]`: the velocity index of the
        package's joint i in it; the drive constants per joint, in the package's order."""
        lib = load()
        n = int(model.nv)
        self.n = n
        index = np.ascontiguousarray(velocity_index, dtype=np.int32)
        # per joint, in the package's order; the library copies them into its handle
        self._constants: List[FloatArray] = [
            _doubles(stiffness, n, 'stiffness'),
            _doubles(gear_ratio, n, 'gear_ratio'),
            _doubles(link_friction, n, 'link_friction'),
            1.0 / _doubles(inductance, n, 'inductance'),
        ]
        error = ctypes.create_string_buffer(512)
        handle = lib.fjedr_arm_new(
            model.saveToString().encode(),
            n,
            index.ctypes.data,
            *(c.ctypes.data for c in self._constants),
            error,
            len(error),
        )
        if not handle:
            raise NativeBuildError(
                f'the compiled period refused the model: {error.value.decode()}'
            )
        self._lib, self._handle = lib, handle
        self._buffers: Optional[Tuple[Any, ...]] = None
        weakref.finalize(self, lib.fjedr_arm_free, handle)

    def accelerations(self, q: Vector, qdot: Vector, torque: Vector) -> FloatArray:
        """q_ddot by the library's ABA, in the package's joint order."""
        args = [
            _doubles(v, self.n, name) for v, name in ((q, 'q'), (qdot, 'qdot'), (torque, 'torque'))
        ]
        out = np.empty(self.n)
        self._lib.fjedr_arm_accelerations(
            self._handle, *(a.ctypes.data for a in args), out.ctypes.data
        )
        return out

    @staticmethod
    def prepare(
        coefficients: List[FloatArray],
        a: FloatArray,
        n: int,
        inertia: Optional[FloatArray] = None,
        allowed: Optional[FloatArray] = None,
    ) -> Tuple[FloatArray, ...]:
        """The arrays advance() takes for one integrator: its six ETDRK4 coefficient matrices in
        one C-ordered block, and A's link rows; made once per integrator (they are large). With
        the D(q) it was made at and how far each entry may move before it is made again, also
        those, for advance(..., within=True)."""
        stack = np.ascontiguousarray(np.stack(coefficients), dtype=float)
        prepared = [stack, np.ascontiguousarray(a[n : 2 * n], dtype=float)]
        if inertia is not None and allowed is not None:
            prepared += [np.ascontiguousarray(m, dtype=float) for m in (inertia, allowed)]
        return tuple(prepared)

    def advance(
        self,
        prepared: Tuple[FloatArray, ...],
        net: FloatArray,
        steps: int,
        x: FloatArray,
        within: bool = False,
    ) -> Optional[FloatArray]:
        """x after `steps` ETDRK4 steps of the integrator `prepared` with the net armature
        voltage `net` held: FJEDRPlant._integrate's loop, in one call. within=True (`prepared`
        with its D and allowance): None, not stepped, where D(q) at x has moved beyond it."""
        # through buffers of its own, whose addresses are taken once: a period's call is short
        # enough for numpy's ctypes attributes to be a good part of it
        buffers = self._buffers
        if buffers is None or buffers[0] is not prepared:
            state, voltage = np.empty(5 * self.n), np.empty(self.n)
            pointers = [a.ctypes.data for a in (*prepared[:2], voltage)]
            limits = [a.ctypes.data for a in prepared[2:]]
            buffers = (prepared, state, voltage, pointers, state.ctypes.data, limits)
            self._buffers = buffers
        _, state, voltage, (stack, link_rows, net_at), state_at, limits = buffers
        state[:] = x
        voltage[:] = net
        if within:
            moved = self._lib.fjedr_arm_advance_within(
                self._handle, stack, link_rows, net_at, steps, state_at, *limits
            )
            if moved:
                return None
        else:
            self._lib.fjedr_arm_advance(self._handle, stack, link_rows, net_at, steps, state_at)
        return state.copy()


class CompiledPeriod:
    """What a plant keeps of the library: its arm, and the arrays of the integrator it last
    stepped with (remade only when the plant remakes its integrator)."""

    def __init__(self, arm: NativeArm) -> None:
        self.arm = arm
        self._made_for: Any = None
        self._prepared: Tuple[FloatArray, ...] = ()

    def _prepared_for(self, made: Tuple[Any, ...]) -> Tuple[FloatArray, ...]:
        if self._made_for is not made[0]:
            self._prepared = NativeArm.prepare(
                made[0].coefficients(), made[1], self.arm.n, *made[2:4]
            )
            self._made_for = made[0]
        return self._prepared

    def advance(
        self, made: Tuple[Any, ...], net: FloatArray, steps: int, x: FloatArray
    ) -> FloatArray:
        """x after `steps` steps of a plant's integrator `made` (its ETDRK4, the A it was made
        for, the D(q) it was made at, how far each entry of D may move)."""
        out = self.arm.advance(self._prepared_for(made), net, steps, x)
        assert out is not None  # (None only within=True)
        return out

    def advance_within(
        self, made: Tuple[Any, ...], net: FloatArray, steps: int, x: FloatArray
    ) -> Optional[FloatArray]:
        """The same, or None where D(q) at x has moved beyond the allowance: FJEDRPlant._stepper's
        test in the same call (the period's inertia is not taken from Python)."""
        return self.arm.advance(self._prepared_for(made), net, steps, x, within=True)


def compiled_period(
    robot: Any, motors: Any, link_friction: Vector, required: Optional[bool]
) -> Tuple[Optional[CompiledPeriod], str]:
    """The compiled period for a plant's robot, or None, and which path the plant takes and why.

    Only a URDF robot (Pinocchio's model) has one. `required`: True, a failure to build raises
    NativeBuildError; False, the Python path; None, the compiled period where it can be had."""
    model = getattr(robot, 'model', None)
    if required is False or model is None or not hasattr(robot, 'velocity_index'):
        return None, 'Python'
    if required is None and not wanted():
        return None, 'Python (FJEDR_NATIVE=0)'
    try:
        arm = NativeArm(
            model,
            robot.velocity_index,
            motors.stiffness,
            motors.gear_ratio,
            link_friction,
            motors.inductance,
        )
    except NativeBuildError as exc:
        if required:
            raise
        return None, f'Python (the compiled period is unavailable: {exc})'
    return CompiledPeriod(arm), 'compiled'
