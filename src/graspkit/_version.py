"""The installed graspkit version, in a module of its own at the bottom of the stack: the shared
layers stamp it into bundles and reports without importing the top package ``graspkit`` (whose
``__init__`` may import from the layers above them)."""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("graspkit")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"
