"""quadmfc: a MuJoCo testbed for quadrotor position control (PD vs model-free iPD)."""

__version__ = "0.1.0"
