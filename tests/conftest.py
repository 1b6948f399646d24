"""Shared arms for the model tests: the paper's arm at several rod counts and a 3-link arm
whose links differ in everything (lengths, rods 7, 5, 11, masses, EI, damping, hubs), with
a payload."""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy  # noqa: F401  (loads numpy's BLAS before the limit below)
import pytest
import scipy.linalg  # noqa: F401  (loads scipy's own BLAS)
from threadpoolctl import threadpool_limits

from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

# analytical.py sits beside the tests: importable whatever pytest's import mode
sys.path.insert(0, str(Path(__file__).parent))

if os.environ.get("PYTEST_XDIST_WORKER"):
    # pytest-xdist runs one worker per core: a second BLAS thread per worker would only contend for
    # the cores.  Only the BLAS libraries already loaded are limited: numpy's and scipy's, imported above.
    threadpool_limits(limits=1, user_api="blas")

THREE_LINKS = (
    LinkParams(length=0.62, segments=7, mass=0.47, EI=5.3, damping=0.11, hub_mass=1.3, hub_inertia=0.085),
    LinkParams(length=0.41, segments=5, mass=0.29, EI=2.9, damping=0.063, hub_mass=0.72, hub_inertia=0.043),
    LinkParams(length=0.33, segments=11, mass=0.19, EI=1.45, damping=0.027, hub_mass=0.38, hub_inertia=0.0155),
)
THREE_LINK_PAYLOAD = PayloadParams(mass=0.16, inertia=0.0043)


@pytest.fixture(scope="session")
def three_link_arm() -> ArmParams:
    """Three links that all differ, rods 7, 5 and 11, with a payload."""
    return ArmParams(links=THREE_LINKS, payload=THREE_LINK_PAYLOAD)


@pytest.fixture(scope="session")
def mixed_arm() -> ArmParams:
    """The 3-link arm with its middle link in the ``second_order`` discretization."""
    links = (THREE_LINKS[0], replace(THREE_LINKS[1], discretization="second_order"), THREE_LINKS[2])
    return ArmParams(links=links, payload=THREE_LINK_PAYLOAD)


@pytest.fixture(scope="session")
def paper_arm_factory():
    """segments -> the paper's two-link arm with that many rods per link."""

    def make(segments: int, **overrides) -> ArmParams:
        link = LinkParams(segments=segments, **overrides)
        return ArmParams(links=(link, link))

    return make
