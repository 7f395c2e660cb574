"""A robot's rigid-body dynamics, eq. (1), from its URDF, by Pinocchio (CRBA, RNEA and ABA).

The URDF gives the kinematic tree and the links' inertias; `joint_names` picks the actuated joints
(revolute or continuous), in the order the package uses. Fixed joints are merged into their parent
body (Pinocchio does so); every other movable joint is locked at 0. A continuous joint is read as
a revolute one without limits: Pinocchio would otherwise give it a (cos, sin) pair of coordinates,
while eq. (1)'s q is one angle per joint. The flexible joint and the drive are not in the URDF
(it has no standard place for them): they stay in the parameter file, per joint.
"""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import ModelError
from .types import FloatArray, Vector

__all__ = [
    'ACTUATED_TYPES',
    'DEFAULT_GRAVITY',
    'PACKAGE_SCHEME',
    'MASS_CEILING',
    'INERTIA_CEILING',
    'URDF_SIZE_LIMIT',
    'PackageShare',
    'own_share',
    'resolve_urdf_path',
    'read_urdf',
    'prepare_urdf',
    'UrdfRobot',
]

ACTUATED_TYPES = ('revolute', 'continuous')
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)  # m/s^2, in the URDF's world (root link) frame


PACKAGE_SCHEME = 'package://'
# What a robot's URDF may hold, as the parameter files have ceilings for the gains: a link of more
# than 10 t or 10^4 kg*m^2 (the largest industrial arms' links are below 1 t) is a typo or a unit
# mix-up, and its run would diverge; a URDF over 4 MiB is not a robot description (meshes are
# files of their own), and /robot_description publishes it whole
MASS_CEILING = 1.0e4  # kg
INERTIA_CEILING = 1.0e4  # kg*m^2, the largest principal moment
URDF_SIZE_LIMIT = 4 * 1024 * 1024  # bytes


PackageShare = Callable[[str], Path]  # a package's name -> its share folder


def own_share(package: str) -> Path:
    """fjedr_ros's share folder, found without ROS: the source tree it is imported from (it holds
    urdf/ and params/ as the installed share folder does), else the share folder of the
    environment it is installed in. Another package needs the ament index, which the layers
    above the core pass in (recording/packages.py)."""
    source_tree = Path(__file__).resolve().parents[2]
    installed = Path(sys.prefix) / 'share' / package
    if package == 'fjedr_ros':
        for folder in (source_tree, installed):
            if (folder / 'package.xml').is_file():
                return folder
    raise ModelError(
        f'{PACKAGE_SCHEME}{package}',
        f"names package '{package}', which is not fjedr_ros: only a command or node that reads "
        'the ament index finds it (or give the file\'s path)',
    )


def resolve_urdf_path(
    path: str, parameter_file: Optional[str] = None, package_share: PackageShare = own_share
) -> str:
    """The absolute path of a URDF given as an absolute path, a package:// address (inside that
    package's share folder, which `package_share` finds), or a path relative to the parameter
    file it was read from (relative to the working folder when it was not read from a file)."""
    if path.startswith(PACKAGE_SCHEME):
        package, _, rest = path[len(PACKAGE_SCHEME) :].partition('/')
        share = package_share(package).resolve()
        resolved = (share / rest).resolve()
        if not resolved.is_relative_to(share):
            raise ModelError(
                path, f'leaves the share folder of {package} ({share}): name a file inside it'
            )
    else:
        resolved = Path(path).expanduser()
        if not resolved.is_absolute() and parameter_file and Path(parameter_file).is_file():
            resolved = Path(parameter_file).resolve().parent / resolved
        resolved = resolved.resolve()
    if not resolved.exists():
        raise ModelError(str(resolved), f'(from {path!r}) does not exist')
    if not resolved.is_file():
        raise ModelError(str(resolved), f'(from {path!r}) is not a regular file')
    return str(resolved)


def read_urdf(path: str) -> str:
    """The URDF's text; ModelError naming the file when it cannot be read or is larger than
    URDF_SIZE_LIMIT."""
    try:
        size = Path(path).stat().st_size
        if size > URDF_SIZE_LIMIT:
            raise ModelError(
                path,
                f'is {size / 2**20:.1f} MiB, more than a robot description is '
                f'({URDF_SIZE_LIMIT / 2**20:g} MiB at most; meshes belong in their own files)',
            )
        return Path(path).read_text(encoding='utf-8')
    except OSError as exc:
        raise ModelError(path, f'cannot be read: {exc.strerror}') from None


def _inertial_problem(link: ET.Element) -> Optional[str]:
    """What is wrong with a link's <inertial>, or None."""
    inertial = link.find('inertial')
    if inertial is None:
        return None  # a massless link (a frame), as URDFs have for tool and base frames
    mass_tag, tensor = inertial.find('mass'), inertial.find('inertia')
    try:
        mass = float(mass_tag.get('value', 'nan')) if mass_tag is not None else 0.0
        names = ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')
        i = {k: float(tensor.get(k, 0.0)) for k in names} if tensor is not None else {}
    except (TypeError, ValueError):
        return 'has an <inertial> whose mass or inertia is not a number'
    if not np.isfinite(mass) or mass < 0.0:
        return f'has mass {mass:g} kg (must be finite and >= 0)'
    if mass > MASS_CEILING:
        return f'has mass {mass:g} kg, more than a robot link has (at most {MASS_CEILING:g} kg)'
    if not i:
        return None if mass == 0.0 else 'has a mass but no <inertia>'
    matrix = np.array(
        [
            [i['ixx'], i['ixy'], i['ixz']],
            [i['ixy'], i['iyy'], i['iyz']],
            [i['ixz'], i['iyz'], i['izz']],
        ]
    )
    if not np.isfinite(matrix).all():
        return 'has a non-finite inertia'
    if mass == 0.0 and not matrix.any():
        return None
    moments = np.linalg.eigvalsh(matrix)
    smallest, largest = float(moments[0]), float(moments[-1])
    if largest > INERTIA_CEILING:
        return (
            f'has a principal moment of inertia of {largest:g} kg*m^2, more than a robot link '
            f'has (at most {INERTIA_CEILING:g} kg*m^2)'
        )
    if smallest <= 0.0:
        return (
            f'has an inertia that is not positive definite (smallest eigenvalue {smallest:.3g} '
            'kg*m^2)'
        )
    return None


def prepare_urdf(text: str, source: str, joint_names: Sequence[str]) -> str:
    """The URDF text checked for what the dynamics need, with continuous joints made revolute.

    Raises ModelError naming the file (and the joint or link) for XML that does not parse, an
    actuated joint that is missing or not revolute, and a link with a bad inertia."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(source, f'is not valid XML: {exc}') from None
    if root.tag != 'robot':
        raise ModelError(source, f'is not a URDF (its root element is <{root.tag}>, not <robot>)')
    joints = {j.get('name', ''): j for j in root.iter('joint')}
    for name in joint_names:
        joint = joints.get(name)
        if joint is None:
            known = ', '.join(
                sorted(n for n, j in joints.items() if j.get('type') in ACTUATED_TYPES)
            )
            raise ModelError(
                source, f"has no joint '{name}' (its revolute and continuous joints: {known})"
            )
        if joint.get('type') not in ACTUATED_TYPES:
            raise ModelError(
                source,
                f"joint '{name}' is {joint.get('type')!r}; an actuated joint of eq. (1) must be "
                'revolute or continuous',
            )
    for link in root.iter('link'):
        problem = _inertial_problem(link)
        if problem:
            raise ModelError(source, f"link '{link.get('name')}' {problem}")
    for joint in joints.values():
        if joint.get('type') == 'continuous':
            joint.set('type', 'revolute')
            limit = joint.find('limit')
            if limit is None:
                limit = ET.SubElement(joint, 'limit')
            limit.set('lower', '-1e10')
            limit.set('upper', '1e10')
            limit.set('effort', limit.get('effort', '0'))
            limit.set('velocity', limit.get('velocity', '0'))
    return ET.tostring(root, encoding='unicode')


class UrdfRobot:
    """D(q), C(q, q_dot) and g(q) of a URDF's actuated joints, and q_ddot directly (ABA)."""

    constant_inertia = False

    def __init__(
        self,
        urdf: str,
        joint_names: Sequence[str],
        gravity: Vector = DEFAULT_GRAVITY,
        source: str = '<urdf>',
    ) -> None:
        """`urdf` is the URDF's text; `source` names it (its path) in every error."""
        self.source = source
        self.joint_names = list(joint_names)
        self.urdf = urdf
        text = prepare_urdf(urdf, source, self.joint_names)
        # imported here: a quarter of a second, which only a URDF robot pays
        import pinocchio as pin  # type: ignore[import-untyped]

        self._pin = pin
        try:
            full = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(source, f'cannot be read by Pinocchio: {exc}') from None
        locked = [
            full.getJointId(name)
            for name in full.names[1:]
            if name not in self.joint_names and full.joints[full.getJointId(name)].nv > 0
        ]
        model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        model.gravity.linear = np.asarray(gravity, dtype=float)
        self.model, self.data = model, model.createData()
        self.n = len(self.joint_names)
        if model.nv != self.n:
            raise ModelError(source, f'leaves {model.nv} free coordinates for {self.n} joints')
        ids = [model.getJointId(name) for name in self.joint_names]
        # Pinocchio orders joints depth-first; the package orders them as joint_names does
        self._index = np.array([model.joints[j].idx_v for j in ids])
        self.velocity_index = self._index  # for core/native: the package's joint i is its [i]
        self._lower = np.tril_indices(self.n, -1)
        self._identity = bool(np.array_equal(self._index, np.arange(self.n)))
        self._inverse = np.argsort(self._index)
        self._check_masses(ids)

    def _check_masses(self, ids: List[int]) -> None:
        """Every actuated joint moves some mass and inertia, so that D(q) is invertible."""
        model = self.model
        for name, j in zip(self.joint_names, ids):
            if sum(model.inertias[k].mass for k in model.subtrees[j]) <= 0.0:
                raise ModelError(
                    self.source,
                    f"joint '{name}' moves no mass (zero total mass below it): D(q) is singular",
                )
        d = self.inertia(np.zeros(self.n))
        try:
            np.linalg.cholesky(d)
        except np.linalg.LinAlgError:
            weakest = self.joint_names[int(np.argmin(np.diag(d)))]
            raise ModelError(
                self.source,
                f"gives a singular D(q) at q = 0 (joint '{weakest}' moves no inertia about its "
                'axis)',
            ) from None

    # Pinocchio's order <-> the package's
    def _in(self, x: Vector) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return x if self._identity else x[self._inverse]

    def _out(self, x: FloatArray) -> FloatArray:
        return np.array(x) if self._identity else np.asarray(x)[self._index]

    def inertia(self, q: Vector) -> FloatArray:
        m = self._pin.crba(self.model, self.data, self._in(q))
        m[self._lower] = m.T[self._lower]  # CRBA fills the upper triangle
        return m if self._identity else m[np.ix_(self._index, self._index)]

    def coriolis(self, q: Vector, qdot: Vector) -> FloatArray:
        c = self._pin.computeCoriolisMatrix(self.model, self.data, self._in(q), self._in(qdot))
        return np.array(c) if self._identity else c[np.ix_(self._index, self._index)]

    def gravity(self, q: Vector) -> FloatArray:
        return self._out(self._pin.computeGeneralizedGravity(self.model, self.data, self._in(q)))

    def link_poses(self, q: Vector) -> Dict[str, Tuple[FloatArray, FloatArray]]:
        """Every link's pose in the root link's frame at q: its translation and its rotation as a
        quaternion (x, y, z, w), what robot_state_publisher gives a viewer through tf."""
        pin = self._pin
        if not hasattr(self, '_view_data'):  # its own: a viewer never touches the dynamics' data
            self._view_data = self.model.createData()
        data = self._view_data
        pin.framesForwardKinematics(self.model, data, self._in(q))
        links = [i for i, f in enumerate(self.model.frames) if f.type == pin.FrameType.BODY]
        root = data.oMf[links[0]]
        poses = {}
        for i in links:
            relative = root.actInv(data.oMf[i])
            poses[self.model.frames[i].name] = (
                np.array(relative.translation),
                np.array(pin.Quaternion(relative.rotation).coeffs()),
            )
        return poses

    def accelerations(self, q: Vector, qdot: Vector, torque: Vector) -> FloatArray:
        """q_ddot = D^-1 (torque - C q_dot - g) by the articulated-body algorithm."""
        return self._out(
            self._pin.aba(self.model, self.data, self._in(q), self._in(qdot), self._in(torque))
        )
