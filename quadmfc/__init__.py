"""quadmfc: a MuJoCo testbed for quadrotor position control (PD, model-free iPD and baselines).

The Python API is in :mod:`quadmfc.api` and re-exported here, imported on first use so that
``quadmfc --help`` stays fast: ``load``, ``with_controller``, ``fly``, ``compare``,
``evaluate``, ``save_table``, ``plot``, ``record``, ``FlightLog``, ``Scenario``, ``ConfigError``,
``FlightInterrupted``, ``Loop`` (the step-wise closed loop that ``fly`` runs to its end).
"""

__version__ = "0.1.0"

_API = ("ConfigError", "FlightInterrupted", "FlightLog", "Loop", "Scenario", "compare",
        "evaluate", "fly", "load", "plot", "record", "save_table", "with_controller")


def __getattr__(name: str):
    if name in _API:
        from quadmfc import api

        return getattr(api, name)
    raise AttributeError(f"module 'quadmfc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return [*globals(), *_API]
