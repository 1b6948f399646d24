"""What the validation checks share: the default sizes, the single-link case, fitted convergence orders."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

DEFAULT_SEGMENTS = (5, 10, 20, 40, 99, 200)  # rods, the convergence studies at their default sizes
DEFAULT_REFERENCE_SEGMENTS = 99  # rods per link, the paper's: single-link cases, elastica sweeps, the paper's arm

NO_PAYLOAD = PayloadParams(mass=0.0, inertia=0.0)

PAPER_PAYLOAD = PayloadParams()  # 0.1 kg, 0.005 kg m^2


def single_link(
    *, segments: int, discretization: str, payload: PayloadParams = NO_PAYLOAD, link: LinkParams = LinkParams()
) -> ArmModel:
    """One link (the paper's by default) with ``segments`` rods, as an arm of one link."""
    return ArmModel.from_params(
        ArmParams(links=(replace(link, segments=segments, discretization=discretization),), payload=payload)
    )


def fitted_order(segments, errors) -> float:
    """Convergence order p of |error| ~ C n^-p: least squares of log|error| on log n.

    Parameters
    ----------
    segments : array_like, (S,)
        Rod counts n.
    errors : array_like, (S,)
        Errors, any sign, none zero.
    """
    n = np.log(np.asarray(segments, dtype=float))
    return float(-np.polyfit(n, np.log(np.abs(np.asarray(errors, dtype=float))), 1)[0])


def local_orders(segments, errors) -> np.ndarray:
    """Order between consecutive rod counts, log(e_i / e_(i+1)) / log(n_(i+1) / n_i), (S - 1, ...)."""
    n = np.log(np.asarray(segments, dtype=float))
    e = np.log(np.abs(np.asarray(errors, dtype=float)))
    return -np.diff(e, axis=0) / np.diff(n).reshape((-1,) + (1,) * (e.ndim - 1))


def frozen(*arrays: np.ndarray) -> None:
    for array in arrays:
        array.setflags(write=False)
