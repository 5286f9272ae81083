"""quadmfc: a MuJoCo testbed for quadrotor position control (PD, model-free iPD and baselines).

The Python API is in :mod:`quadmfc.api` and re-exported here, imported on first use so that
``quadmfc --help`` stays fast: ``load``, ``with_controller``, ``with_reference``, ``fly``,
``compare``, ``evaluate``, ``save_table``, ``plot``, ``record``, ``FlightLog``, ``Scenario``,
``ConfigError``, ``FlightInterrupted``, ``Loop`` (the step-wise closed loop that ``fly`` runs to
its end).

The package by role, one folder each (``tests/test_architecture.py`` checks that no module
imports another's private names and that there is no import cycle; the roles are not strict
layers: the scenario gathers every part's parameters, so it imports the world's and the
controllers' classes):

- the contracts and the configuration, at the top: :mod:`~quadmfc.contracts` (what a
  controller reads, returns and is built with: it imports nothing else of quadmfc),
  :mod:`~quadmfc.schema`, :mod:`~quadmfc.scenario`, :mod:`~quadmfc.resources`,
  :mod:`~quadmfc.versions`;
- :mod:`quadmfc.flight`, the flight core: the step-wise loop, the vehicle and its physics, the
  attitude loop and mixer, the reference, the monitor, the signals and the flight log;
- :mod:`quadmfc.world`: force models, sensor effects, the rotors' lags and faults;
- :mod:`quadmfc.controllers`: PD, iPD, PID, Lee, INDI and plug-ins;
  :mod:`~quadmfc.testing` (their contract, as checks anyone can run);
- :mod:`quadmfc.studies`: sweep, tune, stability, report;
- :mod:`quadmfc.outputs`: metrics, recordings, plots, tables, files;
- the interfaces: :mod:`~quadmfc.api` (the Python API) and :mod:`~quadmfc.cli` (a package: the
  app, its I/O policy, one module per command family), started by :mod:`quadmfc.__main__`.
"""

__version__ = "0.1.0"

_API = ("ConfigError", "FlightInterrupted", "FlightLog", "Loop", "Scenario", "compare",
        "evaluate", "fly", "load", "plot", "record", "save_table", "with_controller",
        "with_reference")


def __getattr__(name: str):
    if name in _API:
        from quadmfc import api

        return getattr(api, name)
    raise AttributeError(f"module 'quadmfc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return [*globals(), *_API]
