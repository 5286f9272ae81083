"""The contract of force models and sensor effects, as checks anyone can run on their own.

    from quadmfc.testing import check_force_model, check_sensor_effect
    check_force_model("./side.py:SideForce", {"force_n": [0.0, 0.5, 0.0]})

Each check builds the kind (its ``Params`` validated from the given table, like a scenario's
``[[forces]]`` entry) and drives it on a synthetic batch, without MuJoCo's physics: a plant
whose state (position, attitude, velocity, body rates, rotor thrusts) is drawn per flight from
its seed and moves with time, or a measurement made the same way. What they ask:

- ``batch``: a flight in a batch of three (other seeds) gets, tick by tick, bit for bit the
  wrench (expanded to each physics step), the measurement and the samples of its signals that
  it gets alone (compute row by row, never with matrix products over the batch);
- ``signals``: ``sample(t)`` gives exactly the declared ``SIGNALS``, each an (n, ...) float
  array of the declared shape;
- ``finite``: on a finite state every wrench, measurement and sample is finite;
- ``untouched``: the plant's state and the measurement given are never written (they are
  given read-only: a write raises, and fails the check).

An exception the kind raises fails the check it raised in (an AssertionError naming it).

Before a kind that is not built in flies, :func:`ensure_world_contract` runs these checks on it
with the entry's params (once per process and params): a breach is a ConfigError naming the
entry, nothing flown (``QUADMFC_NO_CONTRACT_CHECK=1`` skips them, as for controllers).
"""

import dataclasses
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from quadmfc.contracts import Measurement
from quadmfc.controllers.contract import SKIP_ENV
from quadmfc.plugins import CONTAINED, Group
from quadmfc.schema import ConfigError, from_table
from quadmfc.world import forces, sensors
from quadmfc.world.setup import WorldSetup, signals

SEEDS = (3, 4, 5)
DURATION_S = 0.2  # long enough for a delay, a dropout, a gust of the checks' tables


def _read_only(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class SyntheticPlant:
    """A plant's state for ``seeds`` (one flight each) at time t, s: ``qpos`` (n,7) position m
    and unit quaternion w x y z, ``qvel`` (n,6) velocity m/s world and body rates rad/s,
    ``act`` (n,4) rotor thrusts N near hover; each flight's from its own seed, read-only."""

    def __init__(self, seeds: tuple[int, ...], vehicle: Any):
        rows = [np.random.default_rng(seed).standard_normal(20) for seed in seeds]
        self._base = np.stack(rows)
        self.vehicle = vehicle
        self.at(0.0)

    def at(self, t: float) -> None:
        b = self._base
        wobble = np.sin(2 * np.pi * (1.0 + np.abs(b[:, 19:20])) * t)
        quat = np.concatenate([np.full((len(b), 1), 4.0), b[:, 3:6] + 0.3 * wobble], axis=1)
        quat /= np.sqrt((quat * quat).sum(axis=1, keepdims=True))
        self.qpos = _read_only(np.concatenate([b[:, 0:3] + wobble, quat], axis=1))
        self.qvel = _read_only(b[:, 6:12] + wobble)
        hover = self.vehicle.mass_kg * 9.81 / 4
        self.act = _read_only(hover * (1.0 + 0.2 * np.tanh(b[:, 12:16] + wobble)))


def _build(group: Group, kind: str, table: Any, seeds: tuple[int, ...]):
    from quadmfc.flight.vehicle import default
    from quadmfc.scenario import Rates

    cls = group.resolve(kind)
    params = (table if dataclasses.is_dataclass(table) and not isinstance(table, type)
              else from_table(cls.Params, dict(table or {}), f"check {kind}", "params"))
    rates = Rates()
    n_ticks = int(round(DURATION_S * rates.position_hz))
    setup = WorldSetup(len(seeds), seeds, rates, DURATION_S, n_ticks, default(), stream=1)
    return cls, cls(params, setup), rates


def _sampled(cls: type, model: Any, t: float, n: int) -> dict[str, np.ndarray]:
    declared = signals(cls)
    if not declared:
        return {}
    out = model.sample(t)
    assert isinstance(out, Mapping), f"sample({t:g}) returned {type(out).__name__}, not a dict"
    names = {sig.name for sig in declared}
    assert set(out) <= names, f"sample({t:g}) gave undeclared signals {sorted(set(out) - names)}"
    for sig in declared:
        if sig.name not in out:
            continue  # nothing this tick (the drag in still air): the log keeps its fill
        value = np.asarray(out[sig.name])
        assert value.shape == (n, *sig.shape) and value.dtype.kind == "f", (
            f"sample({t:g})[{sig.name!r}]: expected float {(n, *sig.shape)}, got "
            f"{value.dtype} {value.shape}")
        assert np.isfinite(value).all(), f"sample({t:g})[{sig.name!r}] is not finite"
    return {k: np.array(v, dtype=float) for k, v in out.items()}


def _per_step(out: Any, substeps: int, n: int) -> np.ndarray:
    """A model's output for a tick as (substeps, n, 6): force and torque at each step."""
    steps = np.zeros((substeps, n, 6))
    runs = forces.merge([out], substeps) or []
    assert sum(s for s, _ in runs) in (0, substeps), "a Schedule that does not cover the tick"
    at = 0
    for count, wrench in runs:
        if wrench is not None:
            force = np.asarray(wrench.force, dtype=float)
            assert force.shape == (n, 3), f"Wrench.force: expected ({n}, 3), got {force.shape}"
            steps[at:at + count, :, :3] = force
            if wrench.torque is not None:
                torque = np.asarray(wrench.torque, dtype=float)
                assert torque.shape == (n, 3), f"Wrench.torque: expected ({n}, 3)"
                steps[at:at + count, :, 3:] = torque
        at += count
    return steps


def _fly_force(kind: str, table: Mapping[str, Any] | None, seeds: tuple[int, ...]) -> dict:
    cls, model, rates = _build(forces.GROUP, kind, table, seeds)
    from quadmfc.flight.vehicle import default

    plant = SyntheticPlant(seeds, default())
    out: dict[str, list] = {"wrench": []}
    per = rates.attitude_per_position
    for i in range(int(round(DURATION_S * rates.attitude_hz))):
        t = i * rates.attitude_dt
        plant.at(t)
        state = (plant.qpos.copy(), plant.qvel.copy(), plant.act.copy())
        if i % per == 0:
            for name, value in _sampled(cls, model, t, len(seeds)).items():
                out.setdefault(name, []).append(value)
        steps = _per_step(model.update(t, plant), rates.substeps, len(seeds))
        assert np.isfinite(steps).all(), f"update({t:g}) gave a non-finite wrench"
        for name, before, now in zip(("qpos", "qvel", "act"), state,
                                     (plant.qpos, plant.qvel, plant.act), strict=True):
            assert np.array_equal(before, now), f"update({t:g}) changed plant.{name}"
        out["wrench"].append(steps)
    return {k: np.stack(v) for k, v in out.items()}


def _measurement(plant: SyntheticPlant, t: float) -> Measurement:
    from quadmfc.flight.attitude import euler_from_quat

    quat = plant.qpos[:, 3:7]
    return Measurement(t, plant.qpos[:, 0:3], plant.qvel[:, 0:3],
                       _read_only(euler_from_quat(quat)), quat, plant.qvel[:, 3:6],
                       _read_only(plant.act[:, :3] / plant.vehicle.mass_kg))


_FIELDS = ("pos", "vel", "euler", "quat", "omega", "specific_force")


def _fly_effect(kind: str, table: Mapping[str, Any] | None, seeds: tuple[int, ...]) -> dict:
    cls, effect, rates = _build(sensors.GROUP, kind, table, seeds)
    from quadmfc.flight.vehicle import default

    plant = SyntheticPlant(seeds, default())
    attitude = cls.RATE == sensors.ATTITUDE
    period = rates.attitude_dt if attitude else rates.position_dt
    per = rates.attitude_per_position if attitude else 1
    out: dict[str, list] = {"measured": []}
    for i in range(int(round(DURATION_S / period))):
        t = i * period
        plant.at(t)
        given = _measurement(plant, t)
        if attitude:
            got = effect.apply(i, given.quat, given.omega)
            assert isinstance(got, tuple) and len(got) == 2, "apply must return (quat, rates)"
            arrays = [np.asarray(a, dtype=float) for a in got]
            shapes = [(len(seeds), 4), (len(seeds), 3)]
        else:
            got = effect.apply(i, given)
            assert isinstance(got, Measurement), (f"apply returned {type(got).__name__}, "
                                                  "expected a Measurement")
            arrays = [np.asarray(getattr(got, f), dtype=float) for f in _FIELDS]
            shapes = [np.shape(getattr(given, f)) for f in _FIELDS]
        for a, shape in zip(arrays, shapes, strict=True):
            assert a.shape == shape, f"apply({i}): expected {shape}, got {a.shape}"
            assert np.isfinite(a).all(), f"apply({i}) gave a non-finite measurement"
        again = _measurement(plant, t)
        for f in _FIELDS:
            assert np.array_equal(getattr(given, f), getattr(again, f)), (
                f"apply({i}) changed the measurement's {f} it was given")
        out["measured"].append(np.concatenate([a.reshape(len(seeds), -1) for a in arrays], 1))
        if i % per == 0:
            for name, value in _sampled(cls, effect, t, len(seeds)).items():
                out.setdefault(name, []).append(value)
    return {k: np.stack(v) for k, v in out.items()}


def _check(fly, group: Group, kind: str, table: Mapping[str, Any] | None) -> None:
    try:
        together = fly(kind, table, SEEDS)
        for i in (0, 2):
            alone = fly(kind, table, (SEEDS[i],))
            for name, values in together.items():
                # per tick (and per step) the batch's row i against the flight alone
                row = np.take(values, [i], axis=2 if name == "wrench" else 1)
                assert name in alone and np.array_equal(row, alone[name]), (
                    f"batch: {name} of flight {i} differs from the same flight alone")
    except AssertionError as err:
        raise AssertionError(f"{group.what} {kind}: {err}") from None
    except CONTAINED as err:
        from quadmfc.controllers import error_summary

        raise AssertionError(f"{group.what} {kind}: raised {error_summary(err)}") from None


def check_force_model(kind: str, params: Mapping[str, Any] | None = None) -> None:
    """Every check of the module's docstring on the force model ``kind`` (a name,
    ``package.module:Class`` or ``path/file.py:Class``) with ``params`` (its ``[[forces]]``
    keys; default its ``Params``' defaults); AssertionError names the first breach."""
    _check(_fly_force, forces.GROUP, kind, params)


def check_sensor_effect(kind: str, params: Mapping[str, Any] | None = None) -> None:
    """Every check of the module's docstring on the sensor effect ``kind`` with ``params``
    (its ``[[sensors.effects]]`` keys); AssertionError names the first breach."""
    _check(_fly_effect, sensors.GROUP, kind, params)


_PASSED: set[tuple[str, str, str]] = set()  # (group, kind, params) checked in this process


def ensure_world_contract(group: Group, kind: str, params: Any, source: str, key: str) -> None:
    """The contract of the entry ``key`` (``forces[0]``) of a kind that is not built in, with
    its validated ``params``, before it flies: ConfigError naming ``key`` on a breach. Once per
    process per kind and params; nothing with ``QUADMFC_NO_CONTRACT_CHECK=1``."""
    if os.environ.get(SKIP_ENV) == "1":
        return
    memo = (group.what, kind, repr(params))
    if memo in _PASSED:
        return
    check = check_force_model if group is forces.GROUP else check_sensor_effect
    try:
        check(kind, params)
    except AssertionError as err:
        raise ConfigError(source, key, f"fails the {group.what} contract: {err} (to fly it "
                          f"anyway: {SKIP_ENV}=1)") from None
    _PASSED.add(memo)
