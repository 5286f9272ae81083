"""Outputs: what a :class:`~quadmfc.flight.flightlog.FlightLog` becomes, downstream of the
flight (nothing here is imported by the flight core).

- :mod:`~quadmfc.outputs.metrics`: the numbers (RMSE, overshoot, settling, effort...);
- :mod:`~quadmfc.outputs.recording` (Rerun), :mod:`~quadmfc.outputs.plots`,
  :mod:`~quadmfc.outputs.sweepplot`, :mod:`~quadmfc.outputs.export` (Parquet/CSV);
- :mod:`~quadmfc.outputs.outfile` (atomic writes), :mod:`~quadmfc.outputs.style` (colours).
"""
