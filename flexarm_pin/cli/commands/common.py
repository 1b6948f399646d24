"""What the commands share: the arm file's note, the output directory's check, progress lines, the resume hint
after Ctrl-C."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from flexarm_pin.errors import ConfigError

if TYPE_CHECKING:
    from flexarm_pin.model.params import ArmParams


# The note lines of the running command: printed on stderr once it succeeds (flush_notes, from cli.main),
# dropped when it fails, whose stderr is then its one error line; each line once.
NOTES: list[str] = []


def add_note(note: str | None) -> None:
    """Keep a ``note:`` line (if there is one) for stderr, printed when the command succeeds (``flush_notes``)."""
    if note is not None and note not in NOTES:
        NOTES.append(note)


def flush_notes(*, print_them: bool) -> None:
    """Print the pending note lines on stderr (or drop them) and forget them."""
    if print_them:
        for note in NOTES:
            print(note, file=sys.stderr)
    NOTES.clear()


def load_arm_noting(path: str | Path | None) -> ArmParams:
    """``config.load_arm``, with the one note line naming the rig keys that fell back to the paper's values
    (``config.ArmFile.note``; none for no file, an empty one or one that gives them all; ``add_note``)."""
    from flexarm_pin.config.files import read_arm_file

    arm_file = read_arm_file(path)
    add_note(arm_file.note())
    return arm_file.arm


def check_output_dir(path: Path) -> None:
    """An output directory may be new or an existing directory, not a file (ValueError naming it)."""
    if path.exists() and not path.is_dir():
        raise ConfigError(f"output {path} exists and is not a directory")


def progress_lines(quiet: bool) -> Callable[[str], None] | None:
    """Progress lines to stderr, or None with ``--quiet``."""
    return None if quiet else (lambda line: print(line, file=sys.stderr, flush=True))


@contextmanager
def resume_hint(command: str, checkpoint: Path) -> Iterator[None]:
    """On Ctrl-C, tell the user how to resume from ``checkpoint`` if the run wrote one, then re-raise."""
    try:
        yield
    except KeyboardInterrupt:
        if checkpoint.exists():
            print(f"flexarm {command}: rerun the same command to resume from {checkpoint}", file=sys.stderr)
        raise


MOTOR_ANGLES_METAVAR = "THETA"


def add_motor_angles_option(p, *, help: str) -> None:
    """``--motor-angles A1 [A2 ...]`` (rad), also accepted comma-separated (``A1,A2``)."""
    p.add_argument("--motor-angles", nargs="+", metavar=MOTOR_ANGLES_METAVAR, help=help)


def parse_numbers(option: str, words: str | list[str]) -> list[float]:
    """Numbers given space-separated, comma-separated or both (``0.1 0.2``, ``0.1,0.2``), or a ValueError naming ``option``."""
    text = words if isinstance(words, str) else ",".join(words)
    parts = [x for x in text.replace(",", " ").split()]
    try:
        if not parts:
            raise ConfigError(text)
        return [float(x) for x in parts]
    except ValueError as e:
        raise ConfigError(f"{option} must be comma-separated numbers (or separated by spaces), got {text!r}") from e
