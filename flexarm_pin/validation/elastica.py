"""Large static deflection of one link against the exact elastica (dead tip force, end couple)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import LinkParams
from flexarm_pin.model.statics import static_equilibrium
from flexarm_pin.validation.beam_theory import elastica_end_moment, elastica_tip_force
from flexarm_pin.validation.common import fitted_order, frozen, local_orders, single_link

TIP_FORCE_LOADS = (1.0, 3.0, 10.0)  # P L^2 / EI

HALF_CIRCLE = math.pi  # M L / EI of an end couple that bends a link into a half circle

ELASTICA_KINDS = ("tip_force", "end_moment")


@dataclass(frozen=True, eq=False)
class ElasticaComparison:
    """Static tips of one link (motor locked) against the exact elastica.

    One row per case: a rod count at a fixed load (a convergence study) or a
    load at a fixed rod count (a sweep).

    Attributes
    ----------
    discretization : str
    kind : str
        ``"tip_force"`` (dead force P along -y) or ``"end_moment"`` (couple M, +z).
    loads : ndarray, (S,)
        P L^2 / EI or M L / EI per case.
    segments : ndarray of int, (S,)
        Rod counts per case.
    tips : ndarray, (S, 2)
        Chain tip (x, y), m.
    exact_tips : ndarray, (S, 2)
        Elastica tip, m.
    length : float
        Link length L, m.
    shapes : tuple of ndarray
        Chain nodes (``ArmModel.nodes``), (P_s, 2) each, m.
    exact_shapes : tuple of ndarray
        Elastica centre lines, (101, 2) each, m.
    """

    discretization: str
    kind: str
    loads: np.ndarray
    segments: np.ndarray
    tips: np.ndarray
    exact_tips: np.ndarray
    length: float
    shapes: tuple[np.ndarray, ...] = field(repr=False)
    exact_shapes: tuple[np.ndarray, ...] = field(repr=False)

    def __post_init__(self) -> None:
        frozen(self.loads, self.segments, self.tips, self.exact_tips, *self.shapes, *self.exact_shapes)

    @property
    def tip_error(self) -> np.ndarray:
        """|tip - exact tip| / L, (S,)."""
        return np.linalg.norm(self.tips - self.exact_tips, axis=1) / self.length

    @property
    def order(self) -> float:
        """Fitted order of ``tip_error`` in n (meaningful for a convergence study)."""
        return fitted_order(self.segments, self.tip_error)

    @property
    def local_order(self) -> np.ndarray:
        """Order between consecutive cases, (S - 1,) (meaningful for a convergence study)."""
        return local_orders(self.segments, self.tip_error)


def elastica_comparison(
    *,
    discretization: str,
    kind: str,
    loads,
    segments,
    link: LinkParams = LinkParams(),
) -> ElasticaComparison:
    """Equilibria (``statics.static_equilibrium``, motor locked) against the elastica.

    Parameters
    ----------
    discretization : str
    kind : {"tip_force", "end_moment"}
    loads : float or array_like, (S,)
        P L^2 / EI (force along -y) or M L / EI (couple); a scalar is repeated.
    segments : int or array_like, (S,)
        Rod counts; a scalar is repeated.
    link : LinkParams
        Length and EI of the link (the paper's by default).
    """
    if kind not in ELASTICA_KINDS:
        raise ConfigError(f"kind must be one of {ELASTICA_KINDS}, got {kind!r}")
    loads, segments = np.broadcast_arrays(np.asarray(loads, dtype=float), np.asarray(segments, dtype=int))
    loads, segments = np.atleast_1d(loads).copy(), np.atleast_1d(segments).copy()
    L, EI = link.length, link.EI
    tips, exact, shapes, exact_shapes = [], [], [], []
    arms: dict[int, ArmModel] = {}
    for load, n in zip(loads, segments, strict=True):
        arm = arms.setdefault(int(n), single_link(segments=int(n), discretization=discretization, link=link))
        if kind == "tip_force":
            eq = static_equilibrium(arm, force=(0.0, -load * EI / L**2))
            ref = elastica_tip_force(length=L, EI=EI, force=load * EI / L**2)
        else:
            eq = static_equilibrium(arm, moment=load * EI / L)
            ref = elastica_end_moment(length=L, EI=EI, moment=load * EI / L)
        tips.append(eq.tip)
        exact.append(ref.tip)
        shapes.append(arm.nodes(eq.q)[:, :2])
        exact_shapes.append(np.array(ref.xy))
    return ElasticaComparison(
        discretization, kind, loads, segments, np.array(tips), np.array(exact), L, tuple(shapes), tuple(exact_shapes)
    )
