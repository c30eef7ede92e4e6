"""graspkit: the perception of a robotic picking cell.

Importing the package is cheap: it pulls in no torch, open3d or other heavy dependency. Each job
(``verify``, ``grasp``, ``points``, ``scene``, ``material``) lives in its own sub-package and imports
what it needs when used.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("graspkit")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
