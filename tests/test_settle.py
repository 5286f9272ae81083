"""The floor settle steps one flight of each group of alike flights and copies its state
(quadmfc.flight.plant.settle): the result must be what stepping every flight gives, bit for
bit, with per-flight payload masses, rotor gains, persistent and shared MjData batches."""

import numpy as np
import pytest
from mujoco import batch as mjbatch

from quadmfc import scenario
from quadmfc.flight import plant as plant_mod
from quadmfc.flight import sim
from quadmfc.flight.vehicle import PAYLOAD, build_model

STEPS = 250  # plant.SETTLE_S at 500 Hz


def _batch(masses, gains=None, n_persistent=True):
    m = build_model(0.002, 0.1)
    b = mjbatch.Batch(m, len(masses), nthread=2, persistent=n_persistent)
    b.body(PAYLOAD).mass = np.asarray(masses)[:, None]
    b.set_const()
    if gains is not None:
        b.expand("actuator_gainprm")[:, :, 0] = gains
    b.reset()
    b.bind("qpos")[:, 2] = 0.05  # dropped onto the floor: the contacts do work
    return b


def _every_flight_stepped(b, steps):
    """The reference: what the settle did before grouping (every flight stepped)."""
    for done in range(0, steps, plant_mod.SETTLE_CHUNK):
        b.step(nstep=min(plant_mod.SETTLE_CHUNK, steps - done))


@pytest.mark.parametrize("persistent", [True, False])
@pytest.mark.parametrize("masses, gains", [
    ([0.1, 0.3, 0.1, 0.3, 0.2, 0.1], None),  # three masses, repeated
    ([0.0, -0.0, 0.0], None),  # -0.0 is not taken for 0.0 (other bytes)
    ([0.1, 0.1, 0.1, 0.1], [1.0, 1.0, 0.5, 1.0]),  # same mass, another rotor gain
    ([0.2, 0.2, np.nan, np.nan], None),  # hostile masses: MuJoCo's own answer, copied
])
def test_grouped_settle_is_every_flight_stepped_bit_for_bit(persistent, masses, gains):
    gains = None if gains is None else np.asarray(gains)[:, None] * np.ones((1, 4))
    a, b = _batch(masses, gains, persistent), _batch(masses, gains, persistent)
    plant_mod.settle(a, STEPS)
    _every_flight_stepped(b, STEPS)
    assert a.state.tobytes() == b.state.tobytes()
    assert np.array_equal(a.warning, b.warning)
    a.forward(), b.forward()
    for field in ("qacc", "sensordata", "xpos"):
        assert a.bind(field).tobytes() == b.bind(field).tobytes(), field
    assert a.bind("qpos")[0, 2] < 0.05  # it did settle (fell onto its feet)


def test_groups_are_stepped_once(monkeypatch):
    """Six flights of three masses: three flights are stepped, not six."""
    b = _batch([0.1, 0.3, 0.1, 0.3, 0.2, 0.1])
    stepped = []
    step = b.step
    monkeypatch.setattr(b, "step", lambda ids=None, nstep=1: (stepped.append(ids),
                                                              step(ids, nstep)))
    plant_mod.settle(b, STEPS)
    assert all(list(ids) == [0, 1, 4] for ids in stepped)


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_a_batch_of_payload_masses_flies_each_flight_alone_bit_for_bit(engine):
    s = scenario.load("square", ["duration_s=1.0"])
    masses = [0.0, 0.15, 0.0, 0.15, 0.3]
    batch = sim.fly(s, "ipd", n=len(masses), payload_mass_kg=masses, engine=engine)
    for i, mass in enumerate(masses[:3]):  # the distinct ones
        alone = sim.fly(s, "ipd", payload_mass_kg=[mass], engine=engine)
        assert batch.status[i] == alone.status[0]
        for sig in batch.signals:
            a, b = batch.data[sig.name], alone.data[sig.name]
            assert np.array_equal(a if sig.shared else a[i], b if sig.shared else b[0],
                                  equal_nan=True), (i, sig.name)
