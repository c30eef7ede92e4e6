"""graspkit: the perception of a robotic picking cell.

Importing the package is cheap: it pulls in no torch, open3d or other heavy dependency. Each job
(``verify``, ``grasp``, ``points``, ``scene``, ``material``) lives in its own sub-package and imports
what it needs when used.
"""

from graspkit._version import __version__

__all__ = ["__version__"]
