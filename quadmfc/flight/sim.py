"""Fly a batch of flights to its end: :func:`fly` (one scenario, n flights) and
:func:`fly_flights` (one scenario per flight), each a :class:`~quadmfc.flight.loop.Loop`
stepped to its end (see that module for the stages and their order).
"""

from collections.abc import Mapping, Sequence
from typing import Any

from quadmfc.flight.flightlog import FlightLog
from quadmfc.flight.loop import FlightInterrupted, Loop, run_to_end
from quadmfc.scenario import Scenario

__all__ = ["FlightInterrupted", "Loop", "fly", "fly_flights"]  # the Loop's, for callers of fly


def fly(
    scenario: Scenario,
    controller: str = "ipd",
    n: int = 1,
    seeds: Sequence[int] | None = None,
    payload_mass_kg: Sequence[float] | None = None,
    vary: Mapping[str, Sequence[Any]] | None = None,
    **options: Any,
) -> FlightLog:
    """Fly ``n`` flights of ``scenario`` with its controller named ``controller`` (a key of
    ``scenario.controller``: ``[controller.NAME]``), as one batch.

    ``vary`` gives each flight its own values: ``{KEY: [one value per flight]}``, KEY a dotted
    key as ``--set`` writes it (``wind.steady_mps``, ``motor_fault[0].effectiveness``,
    ``controller.pd.kp``, ``sensors.position.delay_s``...), any key that may differ within one
    batch (:data:`quadmfc.flight.population.PER_FLIGHT`); each value is converted and checked
    as in a file. A key that cannot (a rate, the duration, a switch, a count of tables) is one
    ConfigError naming it: a sweep flies such values in separate batches. ``seeds`` and
    ``payload_mass_kg`` are shorthands for ``vary={"seed": ..., "payload.mass_kg": ...}``
    (default: the scenario's for every flight; one of the two forms per key). ``options`` are
    :func:`fly_flights`'s (``nthread``, ``progress``, ``force_models``, ``replace_forces``,
    ``sensor_effects``, ``attitude_effects``, ``rotors``, ``contract``, ``engine``). The flights
    are those of :class:`Loop` stepped to their end.
    """
    return run_to_end(Loop(scenario, controller, n, seeds, payload_mass_kg, vary, **options))


def fly_flights(flights: Sequence[Scenario], controller: str = "ipd", **options: Any) -> FlightLog:
    """Fly one batch: flight i flies ``flights[i]``, which may differ from the others only in
    per-flight keys (:data:`quadmfc.flight.population.PER_FLIGHT`: seed, payload and nominal
    mass, tilt limit, wind, drag coefficients, sensor effects, rotors and faults, the
    controller's numeric parameters; else a ConfigError), with their controller named
    ``controller``. ``options`` (the keywords of :meth:`Loop.from_flights`): ``nthread``
    (MuJoCo's worker threads, default its own), ``progress``, ``force_models``,
    ``replace_forces`` (default true), ``sensor_effects``, ``attitude_effects``, ``rotors``,
    ``contract`` (default true), ``engine`` (default None), as below.

    ``force_models`` (see :mod:`quadmfc.world.forces`) replace the scenario's own of the same
    kind (its ``kind`` attribute, else its class: a given drag model takes the place of the
    scenario's drag and wind) and are added otherwise; ``replace_forces=False`` adds them all.
    ``sensor_effects`` are added to the scenario's own (:mod:`quadmfc.world.sensors`), and
    ``attitude_effects`` to its attitude-rate ones. ``rotors``
    (:class:`quadmfc.world.actuators.PerFlight`; default: each flight's own ``[actuators]``
    and ``[[motor_fault]]``) replaces the flights' rotors. ``progress(fraction)`` is called
    now and then. ``engine`` chooses the path that flies the attitude ticks, ``"numba"``
    (compiled), ``"numba-callback"`` (compiled, inside MuJoCo's step) or ``"numpy"``, the same
    flights (default: ``QUADMFC_ENGINE``, else the callback where it can fly, else numba:
    :mod:`quadmfc.flight.engine`). Ctrl-C ends the flights where they are and raises
    :class:`FlightInterrupted`, whose ``log`` holds them (status ``interrupted``). Bad
    arguments raise one :class:`ConfigError` naming them, before anything is built: every
    flight is validated (the first in full, the others in the parts they do not share with it,
    :func:`quadmfc.scenario.validate`).

    A controller kind that is not built in first passes the quick contract check
    (:func:`quadmfc.controllers.contract.ensure_contract`: a ConfigError if its batch or population
    identity fails, a warning for the rest), unless ``contract`` is false or the environment sets
    ``QUADMFC_NO_CONTRACT_CHECK=1``. A controller that raises (SystemExit too, not
    KeyboardInterrupt) in ``__init__``, ``reset``, ``update`` or its attitude loop, returns a
    command of a wrong shape or not a Command, ends every flight of the batch with status
    ``controller_error``; one whose command is NaN or inf in some rows from a finite measurement
    ends those flights. The measurement and reference it gets are read-only. The flights are those
    of :meth:`Loop.from_flights` stepped to their end.
    """
    return run_to_end(Loop.from_flights(flights, controller, **options))

