"""The package's version, at the bottom of the layers (every output's provenance names it)."""

__version__ = "0.1.0"
