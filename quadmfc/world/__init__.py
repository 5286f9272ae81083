"""The world the vehicle flies in, beside its own physics: what pushes it, what it measures,
and what its rotors actually do.

- :mod:`~quadmfc.world.forces`: force models (RotorS rotor drag, steady wind, gusts, Dryden
  turbulence, impulses and held forces);
- :mod:`~quadmfc.world.sensors`: sensor effects (noise, bias, delay, dropout; position- and
  attitude-rate channels);
- :mod:`~quadmfc.world.actuators`: the rotors' first-order lag and faults.
"""
