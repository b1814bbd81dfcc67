"""The installed version of mpsflow (a module of its own: the package and its modules read it)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mpsflow")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"
