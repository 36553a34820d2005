"""Version of the installed package (falls back to the source tree's)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    VERSION = version("flatcad")
except PackageNotFoundError:
    VERSION = "0.1.0"
