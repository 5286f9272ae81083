"""Scenarios: TOML files validated into frozen dataclasses.

Every field has a default; a scenario file states only what differs. Units are in the key names
(``_s``, ``_m``, ``_hz``, ``_kg``, ``_n``, ``_deg``). A bundled scenario is named by its file
stem in ``scenarios/``; any other TOML file by its path, which ends in ``.toml`` or holds a
folder separator. A file may start with a UTF-8 byte order mark. ``--set key=value`` overrides
apply dotted keys to the table before validation, values parsed as TOML.

A ``[controller.NAME]`` table of a kind that is not built in (a file, an import path, an
installed entry point) is kept as written, not validated, when the scenario is loaded: its
validation would import, so execute, the kind's code. Its params are then an
:class:`Unvalidated` (the keys as given); :func:`flown` validates the table of a controller
about to fly (``sim.fly_flights`` calls it), with the checks that depend on the loop rates
(INDI's filter cutoff), so that neither a file nor a rate check of a controller that does not
fly can stop another from flying.

Why above 400 lines: the scenario's schema (a dataclass per table) and its loading (TOML,
``--set``, ``--with`` fragments, validation) are one contract: loading validates against the
schema, field by field, and the two change together.
"""

import dataclasses
import math
import os
import re
import tomllib
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from quadmfc import controllers as controllers_mod
from quadmfc.flight.attitude import AttitudeParams
from quadmfc.plugins import Group, Unvalidated, is_file_kind, unvalidated
from quadmfc.resources import DEFAULT_VEHICLE, MODELS, scenarios_dir
from quadmfc.schema import (
    ENTRY_NAME,
    ConfigError,
    Variant,
    Variants,
    Vec3,
    from_table,
    non_negative,
    param,
    positive,
    to_table,
    to_toml,
)
from quadmfc.world import forces as forces_mod
from quadmfc.world import sensors as sensors_mod
from quadmfc.world.actuators import ActuatorParams, MotorFault
from quadmfc.world.forces.aero import Aero
from quadmfc.world.forces.ground import GroundEffect
from quadmfc.world.forces.pulses import Disturbance
from quadmfc.world.forces.wind import Wind
from quadmfc.world.sensors import spec as sensors_spec

# The mass the controllers believe in by default: Table I's 0.716 kg. It is the controllers'
# belief, not the vehicle's mass (which the model holds): a scenario may make them wrong.
TABLE_I_MASS_KG = 0.716

MAX_RATE_HZ = 1_000_000  # a 1 us timestep; bounded so that 1 / rate is an ordinary float


def _rate(v: int) -> bool:
    return 0 < v <= MAX_RATE_HZ


@dataclass(frozen=True)
class Rates:
    """Loop rates. Each slower rate must divide the faster: substeps are whole numbers."""

    physics_hz: int = param(1000, "MuJoCo step rate, Hz (timestep 1/physics_hz)", _rate,
                            f"an integer in 1..{MAX_RATE_HZ}")
    attitude_hz: int = param(500, "attitude loop and mixer rate, Hz", _rate,
                             f"an integer in 1..{MAX_RATE_HZ}")
    position_hz: int = param(100, "position loop (PD/iPD) rate, Hz; the flight log's rate",
                             _rate, f"an integer in 1..{MAX_RATE_HZ}")

    @property
    def physics_dt(self) -> float:
        """The physics (MuJoCo) step, s."""
        return 1.0 / self.physics_hz

    @property
    def attitude_dt(self) -> float:
        """The attitude loop's (and mixer's) period, s."""
        return 1.0 / self.attitude_hz

    @property
    def position_dt(self) -> float:
        """The position loop's period, s: the flight log's sample period."""
        return 1.0 / self.position_hz

    # the older names, kept for code written against them: ctrl_dt is the attitude period
    sim_dt = physics_dt
    ctrl_dt = attitude_dt
    pos_dt = position_dt

    @property
    def substeps(self) -> int:
        """Physics steps per attitude tick."""
        return self.physics_hz // self.attitude_hz

    @property
    def attitude_per_position(self) -> int:
        return self.attitude_hz // self.position_hz


@dataclass(frozen=True)
class Start:
    on_floor: bool = param(True, "start at rest on the floor below position_m (its z ignored); "
                                 "false: hovering at position_m, rotors at m g / 4")
    position_m: Vec3 = param((0.0, 0.0, 0.0), "start position, m, world ENU")
    yaw_deg: float = param(0.0, "start yaw, deg")


REFERENCE_KINDS = ("step", "waypoints", "circle", "lemniscate", "minsnap", "csv", "callable")
# the reference's lengths, m: far beyond any flight (no limit on the distance from the start:
# a target past limits.max_distance_m is a divergence to fly), and far inside where the
# controllers' arithmetic overflows (the error squared, or times a gain: 1e308 gave NaN
# commands, read as the controller's error)
MAX_REFERENCE_M = 1e6
REFERENCE_EXPECT = "coordinates within +-1e6 m"


def within_reference(v: Any) -> bool:
    """A length, a point or points of a reference, each coordinate within MAX_REFERENCE_M."""
    return all(map(within_reference, v)) if isinstance(v, tuple) else abs(v) <= MAX_REFERENCE_M


def reference_length(v: float) -> bool:
    return 0 < v <= MAX_REFERENCE_M


@dataclass(frozen=True)
class ReferenceSpec:
    """What to track (:mod:`quadmfc.flight.reference` has the mathematics). ``step``: the
    target from t = 0 (a set point). ``waypoints``: from the start position through each
    waypoint in turn, each move a quintic (position, velocity and acceleration continuous, zero
    velocity and acceleration at the waypoints) of ``segment_s`` seconds, then a hold of
    ``hold_s``; the last waypoint is held to the end. ``circle`` (``centre_m``, ``radius_m``,
    ``period_s`` or ``speed_mps``, ``plane``, ``phase_deg``) and ``lemniscate`` (Gerono's figure
    eight, ``size_m`` wide each side of the centre and ``size_m`` tall): a move of
    ``segment_s`` from the start to the first point, a hold of ``hold_s``, then the shape to
    the end of the flight, its speed ramped in over ``ramp_s``. ``minsnap``: minimum-snap
    polynomials from the start through ``waypoints_m`` at ``times_s`` (or times from
    ``mean_speed_mps``), at rest at both ends, free at the waypoints. ``csv``: the rows ``t, x,
    y, z[, yaw_deg]`` of ``file`` (relative to the scenario file), fitted with a low-pass of
    ``smoothing_hz``. ``callable``: from Python only (``quadmfc.with_reference``), recorded as
    ``function = "callable:<qualname>"``."""

    kind: str = param("step", "step, waypoints, circle, lemniscate, minsnap, csv (callable: "
                      "from Python)", choices=REFERENCE_KINDS)
    target_m: Vec3 = param((0.0, 0.0, 1.0), "set point (kind step), m", within_reference,
                           REFERENCE_EXPECT)
    waypoints_m: tuple[Vec3, ...] = param((), "waypoints (kinds waypoints, minsnap), m",
                                          within_reference, REFERENCE_EXPECT)
    segment_s: float = param(5.0, "duration of each move (waypoints), of the move to the first "
                             "point (circle, lemniscate), s", positive, "a positive number")
    hold_s: float = param(0.0, "hold at each waypoint (waypoints), at the first point (circle, "
                          "lemniscate), s", non_negative, "a number >= 0")
    yaw_deg: float = param(0.0, "yaw to hold (yaw = \"fixed\"), deg")
    yaw: str = param("fixed", "fixed (yaw_deg) or tangent (along the horizontal velocity)",
                     choices=("fixed", "tangent"))
    centre_m: Vec3 = param((0.0, 0.0, 1.0), "centre (circle, lemniscate), m", within_reference,
                           REFERENCE_EXPECT)
    radius_m: float = param(1.0, "radius (circle), m", reference_length,
                            "a positive length up to 1e6 m")
    size_m: float = param(1.0, "half-width and height (lemniscate), m", reference_length,
                          "a positive length up to 1e6 m")
    period_s: float = param(0.0, "time of one lap (circle, lemniscate), s; 0: from speed_mps "
                            "(circle)", non_negative, "a time >= 0")
    speed_mps: float = param(0.0, "speed along the circle once ramped in, m/s (with period_s "
                             "= 0)", non_negative, "a speed >= 0")
    plane: str = param("xy", "the shape's plane (circle, lemniscate)",
                       choices=("xy", "xz", "yz"))
    phase_deg: float = param(0.0, "start phase (circle, lemniscate), deg: 0 starts at centre "
                             "+ (radius, 0) for a circle, at the centre for a lemniscate")
    ramp_s: float = param(2.0, "time to ramp the speed in (circle, lemniscate), s", positive,
                          "a positive time")
    times_s: tuple[float, ...] = param((), "time of each waypoint from the start (minsnap), s",
                                       lambda v: all(x > 0 for x in v),
                                       "increasing positive times")
    mean_speed_mps: float = param(0.0, "mean speed that sets the times (minsnap without "
                                  "times_s), m/s", non_negative, "a speed >= 0")
    file: str = param("", "t, x, y, z[, yaw_deg] rows (csv), relative to the scenario file")
    smoothing_hz: float = param(2.0, "the csv fit's half-power frequency, Hz", positive,
                                "a positive frequency")
    function: str = param("", "the Python function (callable), callable:<qualname>: set by "
                          "quadmfc.with_reference")


class CallableReference(ReferenceSpec):
    """A reference given from Python: ``fn(t)`` with ``t`` (K,) s returns position, velocity
    and acceleration (K, 3) each, world ENU (optionally jerk and snap too), shared by a batch's
    flights; recorded in outputs as ``kind = "callable"``, ``function = "callable:<qualname>"``.
    """

    def __init__(self, fn: Any, yaw_deg: float = 0.0, yaw: str = "fixed"):
        name = getattr(fn, "__qualname__", type(fn).__qualname__)
        super().__init__(kind="callable", function=f"callable:{name}", yaw_deg=yaw_deg, yaw=yaw)
        object.__setattr__(self, "fn", fn)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, CallableReference) and other.fn is self.fn
                and super().__eq__(other))

    def __hash__(self) -> int:
        return hash((self.function, id(self.fn)))

    def __reduce__(self):
        return CallableReference, (self.fn, self.yaw_deg, self.yaw)


@dataclass(frozen=True)
class Payload:
    mass_kg: float = param(0.0, "extra mass rigidly attached, kg; unknown to the controllers",
                           non_negative, "a mass >= 0")
    offset_m: Vec3 = param((0.0, 0.0, -0.03), "where, in the body frame, m")


@dataclass(frozen=True)
class Noise:
    """White Gaussian noise on what the position loop measures, drawn per flight from its seed:
    another name for the white noise of the position, velocity and accelerometer channels
    (``sensors.<signal>.std_<u>``), kept on its own random stream so that old files fly as
    they did (see :mod:`quadmfc.world.sensors.channels`); set one or the other per signal."""

    position_std_m: float = param(0.0, "position noise std, m", non_negative, "a number >= 0")
    velocity_std_mps: float = param(0.0, "velocity noise std, m/s", non_negative,
                                    "a number >= 0")
    accel_std_mps2: float = param(0.0, "accelerometer noise std, m/s^2", non_negative,
                                  "a number >= 0")


@dataclass(frozen=True)
class Limits:
    tilt_max_deg: float = param(30.0, "largest desired tilt the position loop may ask, deg",
                                lambda v: 0 < v < 90, "an angle in (0, 90)")
    nominal_mass_kg: float = param(TABLE_I_MASS_KG, "the mass the controllers believe in, kg",
                                   positive, "a positive mass")
    crash_speed_mps: float = param(2.0, "touching the floor faster than this is a crash, m/s",
                                   positive, "a positive speed")
    chatter_thrust_n: float = param(
        3.5, "a thrust command whose tick-to-tick change averages more than this over the last "
             "second means an unstable position loop (diverged), N", positive, "a positive force")
    chatter_tilt_deg: float = param(
        10.0, "the same for the desired tilt, deg per tick", positive, "a positive angle")
    max_distance_m: float = param(100.0, "farther than this from the origin is a divergence, m",
                                  positive, "a positive distance")


def _controller_params(kind: str) -> type:
    return controllers_mod.resolve(kind).Params


def _default_controllers() -> Mapping[str, Variant]:
    """Every controller known by name: the built-ins with their default parameters, the
    installed entry points not loaded (:class:`Unvalidated`, validated if they fly)."""
    out = {}
    for kind in controllers_mod.available():
        name = controllers_mod.INSTANCE.get(kind, kind)
        out[name] = (Variant(kind, _controller_params(kind)()) if kind in controllers_mod.BUILTIN
                     else Variant(kind, unvalidated(kind, {}, "an installed plug-in",
                                                    f"controller.{kind}")))
    return MappingProxyType(out)


def _defer(table: dict[str, Any], source: str) -> dict[str, Variant]:
    """Take out of a scenario's table the ``[controller.NAME]`` tables of kinds that are not
    built in, as :class:`Unvalidated` entries by name (a malformed one stays for
    ``from_table`` to say what is wrong)."""
    tables = table.get("controller")
    if not isinstance(tables, dict):
        return {}
    out = {}
    for name, entry in list(tables.items()):
        if not (ENTRY_NAME.fullmatch(name) and isinstance(entry, dict)):
            continue
        kind = entry.get("kind", name)
        # a name that no entry point has is a typo, said now (finding it imports nothing)
        if (isinstance(kind, str) and kind not in controllers_mod.BUILTIN
                and (":" in kind or kind in controllers_mod.available())):
            rest = {k: v for k, v in entry.items() if k != "kind"}
            out[name] = Variant(kind, unvalidated(kind, rest, source, f"controller.{name}"))
            del tables[name]
    return out


def is_validated(entry: Variant) -> bool:
    """False for a ``[controller.NAME]`` kept as written (see :class:`Unvalidated`)."""
    return not isinstance(entry.params, Unvalidated)


def validate_params(cls: type, table: Mapping[str, Any], source: str, where: str) -> Any:
    """A controller class's ``Params`` from a ``[controller.NAME]`` table (without ``kind``);
    ConfigError for a bad table, and for a ``Params`` that cannot take one (not a dataclass of
    :func:`quadmfc.schema.param` fields with defaults, or one that raises)."""
    try:
        if not dataclasses.is_dataclass(cls.Params):
            raise TypeError(f"{cls.Params!r} is not a dataclass")
        return from_table(cls.Params, dict(table), source, where)
    except ConfigError:
        raise
    except controllers_mod.CONTAINED as err:
        raise ConfigError(source, where, f"{getattr(cls, '__name__', cls)}.Params cannot take "
                          f"this table: {controllers_mod.error_summary(err)} (Params must be a "
                          "frozen dataclass of quadmfc.schema.param fields, each with a "
                          "default)") from None


def flown(s: "Scenario", name: str, source: str | None = None) -> "Scenario":
    """``s`` with its ``[controller.NAME]`` ready to fly: its table validated against the
    kind's ``Params`` if it was kept as written (this imports the kind), and the checks that
    depend on the loop rates; the same for its ``[[forces]]`` and ``[[sensors.effects]]``
    entries of kinds kept as written. ConfigError names the file (or ``source``), key and
    expectation.
    """
    s = _world_flown(s)
    entry = s.controller[name]
    where = f"controller.{name}"
    if not is_validated(entry):
        origin = entry.params.source
        try:
            cls = controllers_mod.resolve(entry.kind)
        except controllers_mod.UnknownKind as err:
            raise ConfigError(origin, f"{where}.kind", str(err)) from None
        entry = Variant(entry.kind, validate_params(cls, to_table(entry.params), origin, where))
        s = replace(s, controller=MappingProxyType({**s.controller, name: entry}))
    # a controller whose parameters depend on the loop rate checks them itself
    check_rates = getattr(entry.params, "check_rates", None)
    problem = check_rates(s.rates) if check_rates is not None else None
    # ... and one whose parameters depend on the flight's duration (the iPD's window)
    check_duration = getattr(entry.params, "check_duration", None)
    if problem is None and check_duration is not None:
        problem = check_duration(s.duration_s, s.rates)
    if problem is not None:
        key, message = problem
        raise ConfigError(source or f"scenario {s.name!r}", f"{where}.{key}", message)
    return s


def _validated(entries: tuple[Variant, ...], group: Group, key: str) -> tuple[Variant, ...]:
    """``entries`` with each one kept as written validated against its kind's ``Params``."""
    out = []
    for i, entry in enumerate(entries):
        if not is_validated(entry):
            origin, where = entry.params.source, f"{key}[{i}]"
            try:
                cls = group.resolve(entry.kind)
            except controllers_mod.UnknownKind as err:
                raise ConfigError(origin, f"{where}.kind", str(err)) from None
            entry = Variant(entry.kind, validate_params(cls, to_table(entry.params), origin,
                                                        where))
        out.append(entry)
    return tuple(out)


def _world_flown(s: "Scenario") -> "Scenario":
    """``s`` with its ``[[forces]]`` and ``[[sensors.effects]]`` validated (see
    :func:`flown`), the rate checks of their params made."""
    forces = _validated(s.forces, forces_mod.GROUP, "forces")
    effects = _validated(s.sensors.effects, sensors_mod.GROUP, "sensors.effects")
    if forces != s.forces or effects != s.sensors.effects:
        s = replace(s, forces=forces, sensors=replace(s.sensors, effects=effects))
    _check_world_rates(s, f"scenario {s.name!r}")
    return s


def _check_world_rates(s: "Scenario", source: str) -> None:
    """The rate checks of the validated ``[[forces]]`` and ``[[sensors.effects]]`` params that
    have one (``check_rates(rates) -> (key, message) | None``)."""
    for key, entries in (("forces", s.forces), ("sensors.effects", s.sensors.effects)):
        for i, entry in enumerate(entries):
            check_rates = getattr(entry.params, "check_rates", None)
            problem = None if check_rates is None else check_rates(s.rates)
            if problem is not None:
                raise ConfigError(source, f"{key}[{i}].{problem[0]}", problem[1])


def _anchored(table: dict[str, Any], path: Path) -> None:
    """The relative file kinds of a file's ``[[forces]]`` and ``[[sensors.effects]]`` made
    absolute, from the folder of the file ``path`` they were read from (so that the scenario
    flies, and prints, the same from any working directory)."""
    sensors = table.get("sensors")
    for entries in (table.get("forces"), sensors.get("effects") if isinstance(sensors, dict)
                    else None):
        for entry in entries if isinstance(entries, list) else ():
            kind = entry.get("kind") if isinstance(entry, dict) else None
            if not isinstance(kind, str):
                continue
            where, sep, attr = kind.rpartition(":")
            if sep and is_file_kind(where) and not Path(where).is_absolute():
                entry["kind"] = f"{os.path.abspath(path.parent / where)}:{attr}"


CONTROLLERS = Variants(
    _controller_params, _default_controllers,
    "what flies: a built-in or entry-point name, package.module:Class, or path/file.py:Class",
)


# A name is safe as a file name and on one line: letters, digits, _, - and ., not . or - first.
NAME = re.compile(r"\w[\w.-]{0,99}")
SEED_END = 2**63  # seeds are int64 in the export
# The body's height resting on its feet, m: <body name="quad" pos="0 0 0.05"> in
# models/quadrotor.xml (a test checks); a start hovering lower would be inside the floor.
REST_HEIGHT_M = 0.05


@dataclass(frozen=True)
class Scenario:
    name: str = param("scenario", "the scenario's name", lambda v: NAME.fullmatch(v) is not None,
                      "a name of letters, digits, _, - and . (not first), up to 100 characters")
    description: str = param("", "one line for `quadmfc scenarios`")
    duration_s: float = param(20.0, "flight time, s", positive, "a positive duration")
    seed: int = param(0, "seed of every random stream (noise, sensors, turbulence)",
                      lambda v: 0 <= v < SEED_END,
                      "an integer in [0, 2^63)")
    vehicle: str = param(DEFAULT_VEHICLE, "the airframe (`quadmfc vehicles`); its mass-based "
                         "defaults (limits.nominal_mass_kg...) are the hummingbird's unless set",
                         choices=tuple(MODELS))
    controllers: tuple[str, ...] = param(
        controllers_mod.COMPARED, "what `quadmfc compare` flies by default (names of "
        "[controller.NAME] tables)", lambda v: len(v) > 0 and len(set(v)) == len(v),
        "a non-empty list of distinct controller names",
    )
    rates: Rates = param(Rates(), "loop rates")
    start: Start = param(Start(), "initial state")
    reference: ReferenceSpec = param(ReferenceSpec(), "what to track")
    payload: Payload = param(Payload(), "extra payload")
    disturbance: tuple[Disturbance, ...] = param((), "external force pulses")
    noise: Noise = param(Noise(), "measurement noise")
    sensors: sensors_spec.Sensors = param(sensors_spec.Sensors(), "per-signal sensor effects")
    actuators: ActuatorParams = param(ActuatorParams(), "the real rotors against the nominal")
    motor_fault: tuple[MotorFault, ...] = param((), "rotor faults")
    aero: Aero = param(Aero(), "aerodynamic drag: rotor drag and rolling moment, body drag")
    wind: Wind = param(Wind(), "the air's motion (steady, gusts, turbulence) and RotorS's wind "
                       "force")
    forces: tuple[Variant, ...] = param(
        (), "more force models, after those of [aero], [wind] and [[disturbance]]: each "
        "[[forces]] names its kind and params", variants=forces_mod.GROUP.variants(
            "a force model: a built-in or entry-point name, package.module:Class, or "
            "path/file.py:Class (a file relative to the scenario's)"))
    ground_effect: GroundEffect = param(GroundEffect(), "Cheeseman-Bennett ground effect "
                                        "(off by default)")
    limits: Limits = param(Limits(), "limits and failure thresholds")
    attitude: AttitudeParams = param(AttitudeParams(), "attitude inner loop")
    controller: Mapping[str, Variant] = param(
        MappingProxyType({}), "each position controller: its kind and parameters",
        variants=CONTROLLERS,
    )


def bundled() -> dict[str, Path]:
    """Bundled scenario name -> file."""
    return {p.stem: p for p in sorted(scenarios_dir().glob("*.toml"))}


def resolve_path(name_or_path: str) -> Path:
    """The TOML file at a path (an argument ending in ``.toml`` or holding a folder separator),
    else the bundled scenario of that name; ConfigError if there is none. So a file or folder in
    the working directory named like a bundled scenario does not shadow it."""
    path = Path(name_or_path)
    separators = [sep for sep in (os.sep, os.altsep) if sep]
    if path.suffix.lower() == ".toml" or any(sep in name_or_path for sep in separators):
        if path.is_dir():
            raise ConfigError(str(path), "", "is a folder, not a scenario file")
        if path.exists() and not path.is_file():
            raise ConfigError(str(path), "", "is not a regular file")
        if not path.is_file():
            raise ConfigError(str(path), "", "no such scenario file")
        return path
    files = bundled()
    if name_or_path in files:
        return files[name_or_path]
    raise ConfigError(
        name_or_path, "", "unknown scenario; bundled: " + ", ".join(files) + " (or a .toml path)"
    )


def parse_override(text: str) -> tuple[str, Any]:
    """``key.sub=value`` -> (dotted key, value parsed as TOML; a bare word is a string)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError("--set", text, "expected KEY=VALUE, e.g. duration_s=10")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key, value


_INDEXED = re.compile(r"(.+)\[(\d+)\]")  # a table of an array of tables: motor_fault[0]


def apply_overrides(table: dict[str, Any], overrides: Iterable[tuple[str, Any]]) -> None:
    """Set each dotted ``key`` (``NAME[i]`` the i-th table of an array of tables) to its
    value in ``table``."""
    for key, value in overrides:
        node = table
        *parents, last = key.split(".")
        for part in parents:
            indexed = _INDEXED.fullmatch(part)
            if indexed:
                tables, i = node.get(indexed[1], []), int(indexed[2])
                if not isinstance(tables, list) or i >= len(tables):
                    count = len(tables) if isinstance(tables, list) else 0
                    raise ConfigError("--set", key, f"got index {i}, but {indexed[1]} has "
                                      f"{count} table(s)")
                child = tables[i]
            else:
                child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError("--set", key, f"{part} is not a table")
            node = child
        node[last] = value


def load(name_or_path: str, overrides: Iterable[str] = (), seed: int | None = None,
         fragments: Iterable[str | Path] = ()) -> Scenario:
    """Read, override and validate a scenario; ConfigError names the file, key and expectation.
    ``overrides`` is a list of ``"key=value"`` strings (``--set``'s), ``seed`` an integer,
    ``fragments`` (``--with``) TOML files merged into the scenario's table (see :func:`merge`),
    in order, before the overrides."""
    if not isinstance(name_or_path, str | os.PathLike):
        raise ConfigError("load", "name_or_path", f"got {type(name_or_path).__name__}, expected "
                          "a bundled scenario's name or a TOML path")
    name_or_path = os.fspath(name_or_path)
    if isinstance(overrides, str | bytes | Mapping) or not isinstance(overrides, Iterable):
        raise ConfigError("load", "overrides", f"got a {type(overrides).__name__}, expected a "
                          "list of \"key=value\" strings, e.g. [\"duration_s=10\"]")
    overrides = list(overrides)
    for i, o in enumerate(overrides):
        if not isinstance(o, str):
            raise ConfigError("load", f"overrides[{i}]", f"got {type(o).__name__} {o!r}, "
                              "expected a \"key=value\" string")
    path = resolve_path(name_or_path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(str(path), "", f"cannot read: {err.strerror or err}") from None
    return parse(data, path, overrides, seed, [read_fragment(f) for f in fragments])


def _read_toml(data: bytes, path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(data.decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(str(path), "", f"TOML syntax error: {err}") from None
    except UnicodeDecodeError as err:
        raise ConfigError(str(path), "", f"cannot read: {err}") from None


def read_fragment(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """A ``--with`` fragment: (its path, its table); ConfigError naming it if it cannot be read,
    is not TOML or holds a key that cannot be merged (a dotted one, or a ``[sweep]`` table)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"--with {path}", "", "is a folder, not a TOML fragment")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(f"--with {path}", "", f"cannot read: {err.strerror or err}") from None
    table = _read_toml(data, path)
    _anchored(table, path)
    if "sweep" in table:
        raise ConfigError(f"--with {path}", "sweep", "a fragment holds scenario keys; a "
                          "[sweep] table belongs in the scenario's file")
    for key in flatten(table):
        if any("." in part for part in key):
            raise ConfigError(f"--with {path}", ".".join(key), "a key with a dot in it cannot be "
                              "merged; rename it")
    return path, table


def flatten(table: dict[str, Any], prefix: tuple[str, ...] = ()) -> dict[tuple[str, ...], Any]:
    """Every leaf of a table (a value that is not a non-empty table) by its key path."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict) and v:
            out.update(flatten(v, (*prefix, k)))
        else:
            out[(*prefix, k)] = v
    return out


def merge(table: dict[str, Any], fragment: dict[str, Any], source: str) -> None:
    """Merge a fragment's table into a scenario's: tables merge key by key (so a fragment's
    ``[controller.pd_tuned]`` joins the scenario's controllers), any other value replaces the
    scenario's. ConfigError (naming ``source``) where a fragment's table meets a value."""
    for key, value in flatten(fragment).items():
        node = table
        for i, part in enumerate(key[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(source, ".".join(key), f"{'.'.join(key[:i + 1])} is not a "
                                  "table in the scenario")
        node[key[-1]] = value


def fragment_overrides(fragment: dict[str, Any]) -> list[str]:
    """A fragment as ``--set`` overrides (``key.sub=value``) that merge the same way."""
    from quadmfc.schema import value_text

    return [f"{'.'.join(k)}={value_text(v)}" for k, v in flatten(fragment).items()]


def parse(data: bytes, path: Path, overrides: Iterable[str] = (),
          seed: int | None = None,
          fragments: Iterable[tuple[Path, dict[str, Any]]] = ()) -> Scenario:
    """The scenario in a file's bytes (UTF-8, a byte order mark allowed), as read from ``path``
    (which errors name, and which names a scenario without a ``name``), with ``fragments``
    (from :func:`read_fragment`) merged; ``load`` without the reading."""
    table = _read_toml(data, path)
    _anchored(table, path)
    table.setdefault("name", re.sub(r"[^\w.-]", "_", path.stem).lstrip(".-")[:100] or "scenario")
    table.pop("sweep", None)  # a sweep's definition: `quadmfc sweep` reads it, flights do not
    fragments = list(fragments)
    for where, fragment in fragments:
        merge(table, fragment, f"--with {where}")
    parsed = [parse_override(o) for o in overrides]
    apply_overrides(table, parsed)
    if seed is not None:
        table["seed"] = seed
    flags = [flag for flag, used in (
        (" and ".join(f"--with {p}" for p, _ in fragments), fragments), ("--set", parsed),
        ("--seed", seed is not None)) if used]
    source = f"{path} (with {' and '.join(flags)})" if flags else str(path)
    tables = table.get("controller")
    named = list(tables) if isinstance(tables, dict) else []
    deferred = _defer(table, source)
    ref = table.get("reference")
    if isinstance(ref, dict) and isinstance(ref.get("file"), str) and ref["file"]:
        ref["file"] = str(path.parent / ref["file"])  # relative to the scenario file
    scenario = from_table(Scenario, table, source)
    if deferred:
        # in from_table's order: the defaults, then the file's other tables as written
        merged = {**scenario.controller, **deferred}
        defaults = list(CONTROLLERS.defaults())
        order = defaults + [n for n in named if n not in defaults]
        scenario = replace(scenario, controller=MappingProxyType(
            {n: merged[n] for n in order if n in merged}))
    check(scenario, source)
    return scenario


def check(s: Scenario, source: str) -> None:
    """The constraints between fields."""
    r = s.rates
    if r.physics_hz % r.attitude_hz:
        raise ConfigError(source, "rates.attitude_hz",
                          f"got {r.attitude_hz}, expected a divisor of physics_hz={r.physics_hz}")
    if r.attitude_hz % r.position_hz:
        raise ConfigError(source, "rates.position_hz",
                          f"got {r.position_hz}, expected a divisor of "
                          f"attitude_hz={r.attitude_hz}")
    problem = s.aero.check_rates(r)
    if problem is not None:
        raise ConfigError(source, f"aero.{problem[0]}", problem[1])
    if s.duration_s < r.position_dt:
        raise ConfigError(source, "duration_s",
                          f"got {s.duration_s}, expected at least one position period")
    if not s.duration_s * r.position_hz <= MAX_TICKS:  # 1e308 s: its tick count overflowed
        raise ConfigError(source, "duration_s", f"got {s.duration_s:g}, expected at most "
                          f"{MAX_TICKS / r.position_hz:g} s ({MAX_TICKS:g} position ticks)")
    if not s.start.on_floor and s.start.position_m[2] < REST_HEIGHT_M:
        raise ConfigError(source, "start.position_m",
                          f"got z = {s.start.position_m[2]}, expected z >= {REST_HEIGHT_M} (the "
                          "resting height, m) with start.on_floor = false")
    far = s.limits.max_distance_m
    if sum(x * x for x in s.start.position_m) > far * far:
        raise ConfigError(source, "start.position_m",
                          f"got {list(s.start.position_m)}, expected within "
                          f"limits.max_distance_m = {far} m of the origin (farther is diverged)")
    check_reference(s.reference, source)
    _check_lap(s.reference, r, source)
    for name in s.controllers:
        if name not in s.controller:
            raise ConfigError(source, "controllers", f"got {name!r}, expected names of "
                              "[controller.NAME] tables: " + ", ".join(s.controller))
    # the controllers' own checks of the rates: flown(), for the controllers that fly
    sensors_spec.check(s, source)
    _check_world_rates(s, source)
    problem = s.wind.turbulence.problem()
    if problem is not None:
        raise ConfigError(source, f"wind.turbulence.{problem[0]}", problem[1])
    for i, d in enumerate(s.disturbance):
        if d.duration_s < r.sim_dt:
            raise ConfigError(source, f"disturbance[{i}].duration_s",
                              f"got {d.duration_s}, expected at least one physics step "
                              f"({r.sim_dt} s)")
    plausible(s, source)


MAX_MINSNAP_WAYPOINTS = 100
# far past any memory (the flight's memory check then names what it would take), within int64
MAX_TICKS = 1e12


def _check_lap(ref: ReferenceSpec, r: Any, source: str) -> None:
    """A circle's or lemniscate's lap at least two position periods (its frequency below the
    position loop's Nyquist): a faster one, sampled once a tick, is aliased into another path
    (speed_mps = 1e308 flew as a position loop "chattering")."""
    if ref.kind not in ("circle", "lemniscate"):
        return
    key, lap = (("period_s", ref.period_s) if ref.period_s > 0 else
                ("speed_mps", 2 * math.pi * ref.radius_m / ref.speed_mps))
    if not lap >= 2 * r.pos_dt:
        raise ConfigError(source, f"reference.{key}", f"got {getattr(ref, key):g}: a lap of "
                          f"{lap:.3g} s, expected at least two position-loop periods "
                          f"({2 * r.pos_dt:g} s at rates.position_hz = {r.position_hz}): "
                          "faster, its samples alias it")


def check_reference(ref: ReferenceSpec, source: str) -> None:
    """The constraints between the ``[reference]`` keys of its kind."""
    if ref.kind in ("waypoints", "minsnap") and not ref.waypoints_m:
        raise ConfigError(source, "reference.waypoints_m",
                          f"expected at least one waypoint for kind = \"{ref.kind}\"")
    if ref.kind == "circle" and (ref.period_s > 0) == (ref.speed_mps > 0):
        raise ConfigError(source, "reference.period_s", f"got period_s = {ref.period_s:g} and "
                          f"speed_mps = {ref.speed_mps:g}, expected exactly one of them > 0 "
                          "for kind = \"circle\"")
    if ref.kind == "lemniscate" and not ref.period_s > 0:
        raise ConfigError(source, "reference.period_s",
                          "expected a positive lap time for kind = \"lemniscate\"")
    if ref.kind == "minsnap" and len(ref.waypoints_m) > MAX_MINSNAP_WAYPOINTS:
        # the solve is dense, its cost the cube of the waypoints: 100 take about a second
        raise ConfigError(source, "reference.waypoints_m", f"got {len(ref.waypoints_m)} "
                          f"waypoints, expected at most {MAX_MINSNAP_WAYPOINTS} for kind = "
                          "\"minsnap\" (a csv reference takes long paths)")
    if ref.kind == "minsnap":
        times = ref.times_s
        if (len(times) > 0) == (ref.mean_speed_mps > 0):
            raise ConfigError(source, "reference.times_s", "expected either times_s or "
                              "mean_speed_mps > 0 for kind = \"minsnap\"")
        if times and (len(times) != len(ref.waypoints_m)
                      or any(b <= a for a, b in zip(times, times[1:], strict=False))):
            raise ConfigError(source, "reference.times_s", f"got {list(times)}, expected "
                              f"{len(ref.waypoints_m)} increasing times, one per waypoint")
    if ref.kind == "csv":
        if not ref.file:
            raise ConfigError(source, "reference.file",
                              "expected a CSV file for kind = \"csv\"")
        from quadmfc.flight import trajectories  # read only for a csv reference

        times = trajectories.read_csv(ref.file)[0]
        span = float(times[-1] - times[0])
        if trajectories.knots(span, len(times), ref.smoothing_hz) > trajectories.MAX_KNOTS:
            top = trajectories.MAX_KNOTS / (4 * span)
            raise ConfigError(source, "reference.smoothing_hz", f"got {ref.smoothing_hz:g}, "
                              f"expected at most {top:.3g} Hz for {ref.file}'s {span:g} s (the "
                              f"fit has at most {trajectories.MAX_KNOTS} knot intervals, 4 per "
                              "period)")
    if ref.kind == "callable" and not isinstance(ref, CallableReference):
        raise ConfigError(source, "reference.kind", "got \"callable\", which is given from "
                          "Python (quadmfc.with_reference), not in a file")


# Plausibility bounds, relative to the vehicle's own mass m and weight m g (read from its compiled
# model, so that they follow the airframe): beyond them an input is a typo, not an experiment.
PAYLOAD_MAX = 10.0  # a payload of at most 10 m
FORCE_MAX = 100.0  # a disturbance force of at most 100 m g
NOMINAL_MASS_RANGE = (0.1, 10.0)  # the mass the controllers believe in, within [0.1, 10] m
# the rotor drag's force per m/s of airspeed at hover over the weight (s/m), and its rolling
# moment's angular acceleration (rad/s^2 per m/s): at most this many times the RotorS
# hummingbird's with its own coefficients (0.021 s/m, 0.26); the hummingbird's coefficients on
# the Crazyflie give 88 and 1700 times (a drag time constant of 55 ms instead of 4.9 s)
AERO_MAX = 10.0


class LiftWarning(UserWarning):
    """A payload heavier than the rotors can lift: the flight will not take off."""


def plausible(s: Scenario, source: str) -> None:
    """Masses and forces within the bounds above, relative to the vehicle; a payload that the
    rotors cannot lift (beyond 4 thrust_max / g - m) is a legitimate experiment, warned of once
    (a :class:`LiftWarning`)."""
    from quadmfc.flight import vehicle  # the model, compiled once, only when a scenario is checked

    v = vehicle.default(s.vehicle)
    m, weight = v.mass_kg, v.mass_kg * vehicle.G
    if s.payload.mass_kg > PAYLOAD_MAX * m:
        raise ConfigError(source, "payload.mass_kg", f"got {s.payload.mass_kg:g}, expected at "
                          f"most {PAYLOAD_MAX:g}x the vehicle's mass, {PAYLOAD_MAX * m:.4g} kg")
    low, high = NOMINAL_MASS_RANGE
    if not low * m <= s.limits.nominal_mass_kg <= high * m:
        raise ConfigError(source, "limits.nominal_mass_kg",
                          f"got {s.limits.nominal_mass_kg:g}, expected within [{low:g}, {high:g}]x "
                          f"the vehicle's mass, [{low * m:.4g}, {high * m:.4g}] kg")
    if s.limits.chatter_thrust_n > 4 * v.thrust_max_n:
        raise ConfigError(source, "limits.chatter_thrust_n", f"got {s.limits.chatter_thrust_n:g}"
                          f" N, expected at most the vehicle's thrust range, 4 x thrust_max = "
                          f"{4 * v.thrust_max_n:.4g} N (a mean change per tick beyond it is no "
                          "check of chatter)")
    if s.aero.rotor_drag:
        _plausible_aero(s, source, v)
    for i, d in enumerate(s.disturbance):
        if math.hypot(*d.force_n) > FORCE_MAX * weight:
            raise ConfigError(source, f"disturbance[{i}].force_n",
                              f"got {math.hypot(*d.force_n):.4g} N, expected at most "
                              f"{FORCE_MAX:g}x the vehicle's weight, {FORCE_MAX * weight:.4g} N")
    lift = 4 * v.thrust_max_n / vehicle.G - m
    if s.payload.mass_kg > lift:
        # no number of this flight in the text: Python says it once, for every such payload
        warnings.warn(LiftWarning(
            f"payload.mass_kg: a payload beyond {lift:.4g} kg (4 x thrust_max / g - the "
            f"vehicle's mass) is more than the rotors can lift: such flights cannot take off"),
            stacklevel=2)


def _plausible_aero(s: Scenario, source: str, v: Any) -> None:
    """The rotor drag and rolling moment within ``AERO_MAX`` times the hummingbird's, each per
    m/s of airspeed at hover (4 |w_hover| c) over the weight and the roll inertia."""
    from quadmfc.flight import vehicle
    from quadmfc.world.forces import aero

    def per_speed(veh: Any, drag: float, moment: float) -> tuple[float, float]:
        w = 4 * math.sqrt(veh.mass_kg * vehicle.G / (4 * veh.k_f))
        return w * drag / (veh.mass_kg * vehicle.G), w * moment / veh.inertia_kgm2[0]

    own = per_speed(v, s.aero.rotor_drag_ns2pm, s.aero.rolling_moment_ns2)
    ref = per_speed(vehicle.default(DEFAULT_VEHICLE), aero.ROTOR_DRAG_NS2PM,
                    aero.ROLLING_MOMENT_NS2)
    for key, got, top, unit in (("rotor_drag_ns2pm", own[0], ref[0], "x the weight"),
                                ("rolling_moment_ns2", own[1], ref[1], "rad/s^2")):
        if got > AERO_MAX * top:
            value = getattr(s.aero, key)
            raise ConfigError(source, f"aero.{key}", f"got {value:g}: {got:.3g} {unit} per m/s "
                              f"of airspeed at hover, expected at most {AERO_MAX:g} times the "
                              f"hummingbird's ({top:.3g}): at most "
                              f"{AERO_MAX * top / got * value:.3g} for this vehicle")


def validate(s: Any, source: str, like: Scenario | None = None) -> None:
    """Validate a scenario built in Python (``dataclasses.replace`` skips what a file goes
    through): every field's own check and :func:`check`. With ``like``, a validated scenario
    that ``s`` differs from only in per-flight keys (:mod:`quadmfc.flight.population`; a batch's
    first flight), the fields ``s`` shares with it (the same objects) are not checked again."""
    if not isinstance(s, Scenario):
        raise ConfigError(source, "", f"got {type(s).__name__}, expected a Scenario "
                          "(quadmfc.load)")
    if like is None:
        table = to_table(s)
        _defer(table, source)  # a user kind's table is validated by flown(), when it flies
        from_table(Scenario, table, source)
    else:
        seed = s.seed
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_END:
            raise ConfigError(source, "seed", f"got {seed!r}, expected an integer in [0, 2^63)")
        # every other part that is not ``like``'s own object, as a file's would be
        changed = [f.name for f in dataclasses.fields(s) if f.name not in ("seed", "controller")
                   and getattr(s, f.name) is not getattr(like, f.name)]
        if changed:
            from_table(Scenario, {k: _plain(getattr(s, k)) for k in changed}, source)
        for name, entry in s.controller.items():
            # a user kind's table kept as written is validated by flown(), when it flies
            if entry is not like.controller.get(name) and is_validated(entry):
                from_table(type(entry.params), to_table(entry.params), source,
                           f"controller.{name}")
    check(s, source)


def _plain(v: Any) -> Any:
    """A part of a scenario (not its controllers) as a file's table would hold it."""
    if isinstance(v, Variant):  # a [[forces]] entry: its kind beside its params
        return {"kind": v.kind, **to_table(v.params)}
    if dataclasses.is_dataclass(v):
        return to_table(v)
    return [_plain(x) for x in v] if isinstance(v, tuple) else v


def differences(s: Scenario, base: Scenario) -> list[str]:
    """What ``s`` sets differently from ``base`` (its file as written), as ``key=value`` in TOML
    syntax, dotted keys in file order: what a figure or recording must say was flown."""
    from quadmfc.schema import to_table, value_text

    def flat(table: dict) -> dict[str, Any]:
        return {".".join(k): v for k, v in flatten(table).items()}

    a, b = flat(to_table(s)), flat(to_table(base))
    return [f"{k}={value_text(v)}" for k, v in a.items() if k != "name" and b.get(k) != v]


def dump(s: Scenario) -> str:
    """The fully resolved scenario as TOML that ``load`` accepts back."""
    return to_toml(s)
