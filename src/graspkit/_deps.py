"""All "is this optional dependency usable" checks in one place.

Open3D needs ``libusb-1.0.so.0`` at import time. Debian ships it as a system package which a fresh
machine may lack; the ``libusb-package`` wheel ships a copy, which we preload with ``ctypes`` so that
``import open3d`` works without anything installed by hand.
"""

from __future__ import annotations

import ctypes
import importlib
import logging
from types import ModuleType

log = logging.getLogger(__name__)

_open3d: ModuleType | None = None


class MissingDependencyError(ImportError):
    """A dependency graspkit needs for this feature is not importable."""


def _preload_libusb() -> None:
    try:
        ctypes.CDLL("libusb-1.0.so.0")
        return
    except OSError:
        pass
    try:
        import libusb_package
    except ImportError as exc:
        raise MissingDependencyError(
            "open3d needs libusb-1.0.so.0; install the 'libusb-package' wheel "
            "(pip install libusb-package) or the system package libusb-1.0-0"
        ) from exc
    path = libusb_package.get_library_path()
    if path is None:
        raise MissingDependencyError("libusb-package ships no libusb-1.0 for this platform")
    ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    log.debug("preloaded %s for open3d", path)


def open3d() -> ModuleType:
    """Import and return Open3D, preloading libusb first when the system lacks it."""
    global _open3d
    if _open3d is None:
        _preload_libusb()
        try:
            _open3d = importlib.import_module("open3d")
        except ImportError as exc:
            raise MissingDependencyError(
                f"cannot import open3d ({exc}); install it with: pip install open3d-cpu"
            ) from exc
    return _open3d


def require(module: str, pip_name: str | None = None) -> ModuleType:
    """Import ``module`` or raise an error that says what to install."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(
            f"this feature needs '{module}': pip install {pip_name or module}"
        ) from exc
