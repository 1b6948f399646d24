"""Shared plumbing at the bottom of the layers: file I/O and provenance."""
