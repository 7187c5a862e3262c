"""beadcol: cross-validation of DEM simulations of a shaken column of Hertzian beads."""

from importlib import metadata

try:
    __version__ = metadata.version("beadcol")
except metadata.PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0+unknown"
