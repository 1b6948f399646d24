"""A controller from the user's own Python file (``flexarm simulate --controller FILE.py:make``).

The file is imported only when the command line or a study file (``study.controller``, in each
sweep worker) names it, never from a scenario;
``make(arm, scenario)`` returns a controller ``u = c(t, q, v)`` (N motor torques, N m),
optionally with ``feedback_gains()`` (see ``stepper.Controller``).  Whatever the
user's code raises, at import, in ``make`` or during the run, comes back as a
``UserCodeError`` that carries the user's traceback, so that the command can show it.
"""

from __future__ import annotations

import importlib.util
import sys
import traceback
from pathlib import Path

import numpy as np

from flexarm_pin.core.jsonio import sha256
from flexarm_pin.errors import ConfigError

PACKAGE_DIR = str(Path(__file__).resolve().parents[1])  # flexarm_pin/, this module being in control/


class UserCodeError(ConfigError):
    """The user's code raised; ``traceback`` is its traceback, the package's own frames left out."""

    def __init__(self, origin: str, error: BaseException):
        super().__init__(f"{origin} raised {type(error).__name__}: {error}")
        frames = [f for f in traceback.extract_tb(error.__traceback__) if not f.filename.startswith(PACKAGE_DIR)]
        self.traceback = "Traceback (most recent call last):\n" + "".join(traceback.format_list(frames))
        self.traceback += "".join(traceback.format_exception_only(type(error), error))


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes: which version of the user's code ran."""
    return sha256(Path(path).read_bytes())


def parse_spec(spec: str) -> tuple[Path, str]:
    """``"path/file.py:make"`` -> (path, function name); ValueError naming what is wrong."""
    file, sep, name = spec.rpartition(":")
    if not sep or not file or not name.isidentifier():
        raise ConfigError(f"--controller must be FILE.py:FUNCTION, got {spec!r}")
    path = Path(file)
    if path.suffix != ".py":
        raise ConfigError(f"--controller file must be a .py file, got {path}")
    if not path.is_file():
        raise ConfigError(f"--controller file not found: {path}")
    return path, name


def load_factory(spec: str):
    """Import the file of ``spec`` (FILE.py:FUNCTION) and return its function."""
    path, name = parse_spec(spec)
    module_name = f"flexarm_user_{path.stem}"
    module_spec = importlib.util.spec_from_file_location(module_name, path)
    if module_spec is None or module_spec.loader is None:
        raise ConfigError(f"--controller file {path} cannot be imported")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[module_name] = module
    try:
        module_spec.loader.exec_module(module)
    except Exception as e:
        raise UserCodeError(f"importing {path}", e) from e
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ConfigError(f"{path} has no function {name!r}")
    return factory


class GuardedController:
    """The user's controller, its output checked ((N,), finite) and its exceptions made ``UserCodeError``.

    ``feedback_gains`` and ``gains_version`` are passed through, so the integrator
    sees what the user's controller declares.
    """

    def __init__(self, controller, origin: str, n_motors: int):
        self.controller = controller
        self.origin = origin
        self.n_motors = n_motors

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        try:
            u = np.asarray(self.controller(t, q, v), dtype=float)
        except Exception as e:
            raise UserCodeError(f"the controller of {self.origin}", e) from e
        if u.shape != (self.n_motors,):
            raise ConfigError(f"the controller of {self.origin} returned shape {u.shape}, the arm has {self.n_motors} motors")
        if not np.all(np.isfinite(u)):
            raise ConfigError(f"the controller of {self.origin} returned non-finite torques {u.tolist()} at t = {t:.6g} s")
        return u

    @property
    def gains_version(self) -> int:
        return getattr(self.controller, "gains_version", 0)

    def feedback_gains(self):
        try:
            return self.controller.feedback_gains()
        except Exception as e:
            raise UserCodeError(f"feedback_gains() of {self.origin}", e) from e


def user_controller(spec: str, arm, scenario):
    """The controller ``make(arm, scenario)`` of ``spec`` returns, guarded, its undeclared feedback estimated.

    Parameters
    ----------
    spec : str
        ``FILE.py:FUNCTION``.
    arm : ArmModel
    scenario : config.Scenario
    """
    from flexarm_pin.simulation.feedback import with_feedback_gains

    factory = load_factory(spec)
    try:
        controller = factory(arm, scenario)
    except Exception as e:
        raise UserCodeError(spec, e) from e
    if not callable(controller):
        raise ConfigError(f"{spec} returned {type(controller).__name__}, not a controller u = c(t, q, v)")
    return GuardedController(with_feedback_gains(controller, arm.motor_v), spec, arm.n_motors)
