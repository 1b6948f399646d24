"""flexarm_pin: highly flexible planar multi-link arms as Hencky bar chains on Pinocchio."""

__version__ = "0.1.0"
