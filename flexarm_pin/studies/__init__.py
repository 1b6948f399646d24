"""Studies built on the layers below: the paper's pipeline, shaped PD, LQG, rest-to-rest, sweeps."""
