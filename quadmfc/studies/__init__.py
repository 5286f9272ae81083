"""Studies: many flights, compared.

- :mod:`~quadmfc.studies.sweep` (a package: spec, planning, flying, statistics): grids and
  random draws of scenario keys, flown in batches, resumable;
- :mod:`~quadmfc.studies.tune`: CMA-ES tuning of a controller's gains under one fair cost;
- :mod:`~quadmfc.studies.stability` and :mod:`~quadmfc.studies.stabilitymap`: the iPD's
  closed-loop stability boundary;
- :mod:`~quadmfc.studies.report`: the one HTML page that puts them together.
"""
