"""The flight core: one batch of flights from a validated scenario to its :class:`FlightLog`.

- :mod:`~quadmfc.flight.loop`: the step-wise closed loop (:class:`~quadmfc.flight.loop.Loop`),
  its stages at their rates; :mod:`~quadmfc.flight.sim`: :func:`~quadmfc.flight.sim.fly` and
  :func:`~quadmfc.flight.sim.fly_flights`, a Loop stepped to its end;
  :mod:`~quadmfc.flight.memory`: what a batch needs and may take;
- the vehicle and its physics: :mod:`~quadmfc.flight.vehicle` (the MuJoCo model),
  :mod:`~quadmfc.flight.plant` (one ``mujoco.batch.Batch``), :mod:`~quadmfc.flight.attitude`
  (the attitude loop), :mod:`~quadmfc.flight.mixer`;
- what the loop follows and watches: :mod:`~quadmfc.flight.reference`,
  :mod:`~quadmfc.flight.monitor` (how a flight ends);
- what it writes: :mod:`~quadmfc.flight.signals` (every logged signal, declared),
  :mod:`~quadmfc.flight.flightlog`; :mod:`~quadmfc.flight.population` (which keys may differ
  within one batch).

Nothing here is imported by this ``__init__``: ``import quadmfc.flight.vehicle`` loads only what
it needs.
"""
