"""Where the URDF templates are: the source checkout's ``urdf_templates/`` or the installed package's.

At the bottom of the layers: the URDF generator (``model.urdf``) reads them, the code fingerprint
(``core.provenance``) hashes them.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def template_dir():
    """The templates beside the imported package: in a source checkout the top-level
    folder itself (even when another checkout is installed editable), else the installed
    ``flexarm_pin.urdf_templates`` (the wheel maps the top-level folder there)."""
    checkout = Path(__file__).resolve().parents[2] / "urdf_templates"
    if (checkout / "robot.xml").is_file():
        return checkout
    return resources.files("flexarm_pin.urdf_templates")
