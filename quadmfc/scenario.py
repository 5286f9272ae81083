"""Scenarios: TOML files validated into frozen dataclasses.

Every field has a default; a scenario file states only what differs. Units are in the key names
(``_s``, ``_m``, ``_hz``, ``_kg``, ``_n``, ``_deg``). A bundled scenario is named by its file
stem in ``scenarios/``; any other TOML file by its path, which ends in ``.toml`` or holds a
folder separator. A file may start with a UTF-8 byte order mark. ``--set key=value`` overrides
apply dotted keys to the table before validation, values parsed as TOML.
"""

import os
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from quadmfc import controllers as controllers_mod
from quadmfc.actuators import ActuatorParams, MotorFault
from quadmfc.attitude import AttitudeParams
from quadmfc.forces.aero import Aero
from quadmfc.forces.wind import Wind
from quadmfc.resources import scenarios_dir
from quadmfc.schema import (
    ConfigError,
    Variant,
    Variants,
    Vec3,
    from_table,
    non_negative,
    param,
    positive,
    to_toml,
)
from quadmfc.sensors import spec as sensors_spec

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
    def sim_dt(self) -> float:
        return 1.0 / self.physics_hz

    @property
    def ctrl_dt(self) -> float:
        """The attitude loop's period, s."""
        return 1.0 / self.attitude_hz

    @property
    def pos_dt(self) -> float:
        return 1.0 / self.position_hz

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


@dataclass(frozen=True)
class ReferenceSpec:
    """``step``: the target from t = 0 (a set point). ``waypoints``: from the start position
    through each waypoint in turn, each move a quintic (position, velocity and acceleration
    continuous, zero velocity and acceleration at the waypoints) of ``segment_s`` seconds, then a
    hold of ``hold_s``; the last waypoint is held to the end."""

    kind: str = param("step", "step or waypoints", choices=("step", "waypoints"))
    target_m: Vec3 = param((0.0, 0.0, 1.0), "set point (kind step), m")
    waypoints_m: tuple[Vec3, ...] = param((), "waypoints (kind waypoints), m")
    segment_s: float = param(5.0, "duration of each move (kind waypoints), s", positive,
                             "a positive number")
    hold_s: float = param(0.0, "hold at each waypoint (kind waypoints), s", non_negative,
                          "a number >= 0")
    yaw_deg: float = param(0.0, "yaw to hold, deg")


@dataclass(frozen=True)
class Payload:
    mass_kg: float = param(0.0, "extra mass rigidly attached, kg; unknown to the controllers",
                           non_negative, "a mass >= 0")
    offset_m: Vec3 = param((0.0, 0.0, -0.03), "where, in the body frame, m")


@dataclass(frozen=True)
class Disturbance:
    """An external force on the body's centre of mass, world frame, over [start_s, start_s +
    duration_s). Both times are rounded to physics steps."""

    start_s: float = param(0.0, "when it starts, s", non_negative, "a time >= 0")
    duration_s: float = param(0.01, "how long, s", positive, "a positive duration")
    force_n: Vec3 = param((0.0, 0.0, 0.0), "force, N, world ENU")


@dataclass(frozen=True)
class Noise:
    """White Gaussian noise on what the position loop measures, drawn per flight from its seed."""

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
    """Every controller known by name, with its default parameters."""
    out = {}
    for kind in controllers_mod.available():
        try:
            out[kind] = Variant(kind, _controller_params(kind)())
        except controllers_mod.UnknownKind:
            continue  # a broken entry point of some installed package: not ours to fail on
    return MappingProxyType(out)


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
    seed: int = param(0, "seed of the measurement noise", lambda v: 0 <= v < SEED_END,
                      "an integer in [0, 2^63)")
    controllers: tuple[str, ...] = param(
        tuple(controllers_mod.BUILTIN), "what `quadmfc compare` flies by default (names of "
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


def apply_overrides(table: dict[str, Any], overrides: Iterable[tuple[str, Any]]) -> None:
    for key, value in overrides:
        node = table
        *parents, last = key.split(".")
        for part in parents:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError("--set", key, f"{part} is not a table")
            node = child
        node[last] = value


def load(name_or_path: str, overrides: Iterable[str] = (), seed: int | None = None,
         fragments: Iterable[str | Path] = ()) -> Scenario:
    """Read, override and validate a scenario; ConfigError names the file, key and expectation.
    ``fragments`` (``--with``) are TOML files merged into the scenario's table (see
    :func:`merge`), in order, before the overrides."""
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
    scenario = from_table(Scenario, table, source)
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
    rate = s.aero.rate_hz(r)
    if r.attitude_hz % rate or rate % r.position_hz:
        raise ConfigError(source, "aero.update_hz",
                          f"got {s.aero.update_hz}, expected 0 or a multiple of position_hz="
                          f"{r.position_hz} that divides attitude_hz={r.attitude_hz}")
    if s.duration_s < r.pos_dt:
        raise ConfigError(source, "duration_s",
                          f"got {s.duration_s}, expected at least one position period")
    if not s.start.on_floor and s.start.position_m[2] < REST_HEIGHT_M:
        raise ConfigError(source, "start.position_m",
                          f"got z = {s.start.position_m[2]}, expected z >= {REST_HEIGHT_M} (the "
                          "resting height, m) with start.on_floor = false")
    if s.reference.kind == "waypoints" and not s.reference.waypoints_m:
        raise ConfigError(source, "reference.waypoints_m",
                          "expected at least one waypoint for kind = \"waypoints\"")
    for name in s.controllers:
        if name not in s.controller:
            raise ConfigError(source, "controllers", f"got {name!r}, expected names of "
                              "[controller.NAME] tables: " + ", ".join(s.controller))
    for name, entry in s.controller.items():
        # a controller whose parameters depend on the loop rate checks them itself
        params = entry.params
        problem = params.check_rates(r) if hasattr(params, "check_rates") else None
        if problem is not None:
            key, message = problem
            raise ConfigError(source, f"controller.{name}.{key}", message)
    sensors_spec.check(s, source)
    for i, d in enumerate(s.disturbance):
        if d.duration_s < r.sim_dt:
            raise ConfigError(source, f"disturbance[{i}].duration_s",
                              f"got {d.duration_s}, expected at least one physics step "
                              f"({r.sim_dt} s)")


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
