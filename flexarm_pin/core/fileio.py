"""File helpers: atomic writes (a failed or interrupted write leaves no partial file) and numeric CSV tables."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from flexarm_pin.errors import ConfigError


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    write_bytes_atomic(path, text.encode())


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is for the temporary name only
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def read_csv_table(path: str | Path, what: str, *, missing: float | None = None) -> tuple[list[str], np.ndarray]:
    """Header names and the rows (K, C) of a numeric CSV file, or a ValueError naming the problem.

    ``missing``: the value of an empty cell (e.g. NaN for measured records); None makes it an error.
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        raise ConfigError(f"cannot read {what} {path}: {e.strerror}") from e
    if not lines or not lines[0].strip():
        raise ConfigError(f"{what} {path} is empty")
    header = [h.strip() for h in lines[0].split(",")]
    rows = [ln for ln in lines[1:] if ln.strip()]
    if not rows:
        raise ConfigError(f"{what} {path} has a header but no rows")

    def cell(x: str) -> float:
        return missing if missing is not None and not x.strip() else float(x)

    cells = [ln.split(",") for ln in rows]
    if any(len(c) != len(header) for c in cells):
        raise ConfigError(f"{what} {path}: every row needs {len(header)} values")
    try:
        data = np.array([[cell(x) for x in c] for c in cells], dtype=float)
    except ValueError as e:
        raise ConfigError(f"{what} {path}: {e}") from e
    return header, data
