"""Where a ROS package's files are: its share folder, from the ament index.

The core resolves `package://` addresses with a lookup it is given (core/urdf_robot.py); this is
the one the commands and nodes give it, so that a robot of any installed package is found.
"""

from pathlib import Path

from ..core.urdf_robot import PACKAGE_SCHEME, own_share
from ..core.errors import ModelError

__all__ = ['ament_share']


def ament_share(package: str) -> Path:
    """The share folder of `package`: fjedr_ros's own as the core finds it (its source tree or
    its installed share folder), else the ament index's (AMENT_PREFIX_PATH)."""
    try:
        return own_share(package)
    except ModelError:
        pass
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        return Path(get_package_share_directory(package))
    except (ImportError, PackageNotFoundError, OSError, ValueError):
        raise ModelError(
            f'{PACKAGE_SCHEME}{package}',
            f"names package '{package}', which the ament index (AMENT_PREFIX_PATH) does not hold",
        ) from None
