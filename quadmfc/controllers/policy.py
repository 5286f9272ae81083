"""A learned policy as a position controller: a numpy MLP read from an ``.npz``.

The observation (layout :data:`LAYOUT_VERSION`) and the action's scaling are those of the
environments (:mod:`quadmfc.envs.tasks` documents them, and builds both with
:func:`observation` and :func:`attitude_command`), so a policy trained there flies here as it
was trained: every position period, the measurement and reference become an observation,
normalised ``clip((o - mean) / sqrt(var + eps), -clip, clip)``, the MLP's output (the action's
mean, clipped to [-1, 1]) becomes the command.

The file (``numpy.savez``, read with ``allow_pickle=False``: numbers and strings only):
``format`` ("quadmfc-policy"), ``layout_version``, ``mode`` ("attitude": the only one that
flies as a controller), ``lookahead`` (0: a controller sees the reference of its tick only),
``n_layers``, ``W0, b0, ...`` (``W`` shaped (inputs, outputs)), ``activations`` (one per layer:
``tanh``, ``relu`` or ``identity``), ``obs_mean``, ``obs_var``, ``obs_clip``, ``obs_eps``, and
``provenance`` (JSON: the training command, seed, steps and versions); optionally ``base``
("pd", or "" for none: the default), ``base_kp`` and ``base_kd`` (3 each, the PD's gains, 1/s^2
and 1/s) and ``residual_scale`` (> 0).

Each layer is evaluated input by input (a sum of rows in a fixed order, not a matrix product
whose rounding depends on the batch): a flight in a batch is the same flight alone, bit for bit.
"""

import functools
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadmfc.contracts import Command, Measurement, Reference, Setup
from quadmfc.controllers.common import tilt_from_acceleration
from quadmfc.flight.vehicle import G
from quadmfc.schema import ConfigError, param, positive

LAYOUT_VERSION = 1
BASE_SIZE = 19  # the observation's entries before the look-ahead points and the last action
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0), "identity": lambda x: x}
SHIPPED = "ars"  # the policy file that ships in the package: quadmfc/data/policies/ars.npz
BASES = ("", "pd")  # what a policy's output is added to: nothing, or the PD's law


def observation(pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, omega: np.ndarray,
                ref: Reference, ahead: list[np.ndarray], last: np.ndarray) -> np.ndarray:
    """(n, 19 + 3 L + 4): the measured ``pos``, ``vel`` (n, 3) world, ``quat`` (n, 4) w x y z,
    ``omega`` (n, 3) body, the reference ``ref`` of the tick, the look-ahead reference points
    ``ahead`` (each (3,) m, world) and the ``last`` action (n, 4); see the module's doc."""
    n = pos.shape[0]
    o = np.empty((n, BASE_SIZE + 3 * len(ahead) + 4))
    o[:, 0:3] = pos - ref.pos
    o[:, 3:6] = vel - ref.vel
    o[:, 6:10] = quat
    o[:, 10:13] = omega
    o[:, 13:16] = ref.vel
    o[:, 16:19] = ref.acc
    for q, point in enumerate(ahead):
        o[:, BASE_SIZE + 3 * q:BASE_SIZE + 3 * q + 3] = point - pos
    o[:, -4:] = last
    return o


def attitude_command(a: np.ndarray, mass: np.ndarray | float, tilt: np.ndarray | float,
                     yaw: float) -> Command:
    """The command of actions ``a`` (n, 4) in [-1, 1]: thrust ``m g (1 + a0)`` N with the
    nominal ``mass`` (kg), roll and pitch ``a1, a2`` times ``tilt`` (rad), ``(a1, a2)`` first
    limited to the unit disc (its direction kept: the tilt's norm stays within the limit), yaw
    ``yaw + a3 pi`` (rad); its acceleration (m/s^2, world) is the thrust over the nominal mass
    along the commanded body z, minus g."""
    mass = np.broadcast_to(np.asarray(mass, dtype=float), a.shape[:1])
    tilt = np.broadcast_to(np.asarray(tilt, dtype=float), a.shape[:1])
    thrust = mass * G * (1.0 + a[:, 0])
    disc = tilt / np.maximum(1.0, np.hypot(a[:, 1], a[:, 2]))
    att = np.empty((a.shape[0], 3))
    att[:, 0] = a[:, 1] * disc
    att[:, 1] = a[:, 2] * disc
    att[:, 2] = yaw + a[:, 3] * np.pi
    return Command(thrust, att, acceleration(thrust, att, mass))


def pd_action(obs: np.ndarray, kp: np.ndarray, kd: np.ndarray,
              tilt: np.ndarray | float) -> np.ndarray:
    """(n, 4) the action of the PD's law u = -(kp e + kd e') (m/s^2, world) at the
    observations ``obs`` (n, d): its tilt as the PD's (the measured yaw, the limit ``tilt``
    rad), its thrust ``(g + u_z) m / (cos phi cos theta)`` (eq. 11, the nominal mass cancels in
    the action), so that :func:`attitude_command` of it is the PD's command (within the
    action's [-1, 1], clipped here)."""
    u = -(kp * obs[:, 0:3] + kd * obs[:, 3:6])
    w, x, y, z = obs[:, 6], obs[:, 7], obs[:, 8], obs[:, 9]
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    up = 1.0 - 2.0 * (x * x + y * y)  # cos(phi) cos(theta): body z's share along world z
    roll, pitch, _ = tilt_from_acceleration(u[:, :2], yaw, tilt)
    a = np.empty((obs.shape[0], 4))
    a[:, 0] = (G + u[:, 2]) / (G * np.where(up == 0.0, 1e-12, up)) - 1.0
    a[:, 1] = roll / tilt
    a[:, 2] = pitch / tilt
    a[:, 3] = 0.0
    return np.clip(a, -1.0, 1.0)


def acceleration(thrust: np.ndarray, att: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """(n, 3) m/s^2, world: ``thrust`` (n,) N over ``mass`` (n,) kg along the body z axis of
    the ZYX angles ``att`` (n, 3) rad, minus g."""
    r, p, y = att[:, 0], att[:, 1], att[:, 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    z = np.stack([cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr], axis=1)
    out = z * (thrust / mass)[:, None]
    out[:, 2] -= G
    return out


@dataclass(frozen=True)
class MLP:
    """The policy read from a file: layers, activations, observation normalisation."""

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activations: tuple[str, ...]
    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_clip: float
    obs_eps: float
    mode: str
    lookahead: int
    provenance: str
    base: str = ""  # "pd": a residual policy on the PD's law (see the module's doc)
    base_kp: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_kd: np.ndarray = field(default_factory=lambda: np.zeros(3))
    residual_scale: float = 1.0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (n, 4) in [-1, 1] of observations (n, d), row by row alike."""
        x = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.obs_eps),
                    -self.obs_clip, self.obs_clip)
        for w, b, f in zip(self.weights, self.biases, self.activations, strict=True):
            y = np.broadcast_to(b, (x.shape[0], b.size)).copy()
            for j in range(w.shape[0]):  # a fixed order of sums, whatever the batch
                y += x[:, j:j + 1] * w[j]
            x = ACTIVATIONS[f](y)
        return np.clip(x, -1.0, 1.0)


def path_of(file: str) -> Path:
    """The file a ``file`` parameter names: ``ars`` the shipped policy, else a path."""
    if file == SHIPPED:
        from quadmfc.resources import policy_path

        return policy_path(SHIPPED)
    return Path(file)


def load(file: str) -> MLP:
    """The policy of ``file`` (see :func:`path_of`); ConfigError naming what is wrong. Read
    again when the file changed (its modification time or size): a policy retrained in place
    within one process is the new one, never the one read before."""
    path = path_of(file)
    try:
        st = path.stat()
    except OSError:
        return _read(path, 0, 0)  # _read says why it cannot be read
    return _read(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=8)
def _read(path: Path, mtime_ns: int, size: int) -> MLP:
    """:func:`load`'s reading of ``path``, cached per version of the file."""
    where = f"policy {path}"
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:  # truncated: BadZipFile
        raise ConfigError(where, "file", f"cannot read it: {err}") from None
    try:
        if str(data["format"]) != "quadmfc-policy":
            raise ConfigError(where, "format", f"got {str(data['format'])!r}, expected "
                              "'quadmfc-policy'")
        version = int(data["layout_version"])
        if version != LAYOUT_VERSION:
            raise ConfigError(where, "layout_version", f"got {version}, expected "
                              f"{LAYOUT_VERSION} (this quadmfc's observation layout)")
        if data["n_layers"].dtype.kind not in "iu" or data["n_layers"].shape:
            raise ConfigError(where, "n_layers", f"got {data['n_layers']!r}, not of its "
                              "type: expected an integer")
        n_layers = int(data["n_layers"])
        if not 1 <= n_layers <= len(data):  # W0, b0 ... each a field of the file
            raise ConfigError(where, "n_layers", f"got {n_layers}, expected 1 or more layers, "
                              "each with its W and b in the file")
        numbers = ["obs_mean", "obs_var", "obs_clip", "obs_eps",
                   *(f"{x}{i}" for i in range(n_layers) for x in "Wb"),
                   *(k for k in ("base_kp", "base_kd", "residual_scale") if k in data)]
        for name in numbers:  # a complex weight would lose its imaginary part unsaid
            if data[name].dtype.kind not in "iuf":
                raise ConfigError(where, name, f"got dtype {data[name].dtype}, not of its "
                                  "type: expected real numbers")
        weights = tuple(np.asarray(data[f"W{i}"], dtype=float) for i in range(n_layers))
        biases = tuple(np.asarray(data[f"b{i}"], dtype=float) for i in range(n_layers))
        mlp = MLP(weights, biases, tuple(str(a) for a in data["activations"]),
                  np.asarray(data["obs_mean"], dtype=float),
                  np.asarray(data["obs_var"], dtype=float), float(data["obs_clip"]),
                  float(data["obs_eps"]), str(data["mode"]), int(data["lookahead"]),
                  str(data["provenance"]), str(data.get("base", "")),
                  np.asarray(data.get("base_kp", np.zeros(3)), dtype=float),
                  np.asarray(data.get("base_kd", np.zeros(3)), dtype=float),
                  float(data.get("residual_scale", 1.0)))
    except ConfigError:
        raise
    except KeyError as err:
        raise ConfigError(where, str(err.args[0]), "missing from the file") from None
    except (TypeError, ValueError) as err:  # a string where a number should be, say
        raise ConfigError(where, "file", f"a field is not of its type: {err}") from None
    d = BASE_SIZE + 3 * mlp.lookahead + 4
    shapes_ok = (len(mlp.activations) == n_layers >= 1
                 and all(w.ndim == 2 and b.shape == (w.shape[1],)
                         for w, b in zip(weights, biases, strict=True))
                 and weights[0].shape[0] == d and weights[-1].shape[1] == 4
                 and mlp.obs_mean.shape == (d,) and mlp.obs_var.shape == (d,)
                 and all(a.shape[1] == b.shape[0] for a, b in zip(weights[:-1], weights[1:],
                                                              strict=True)))
    if not shapes_ok:
        raise ConfigError(where, "W0", "the layers' shapes do not chain from the "
                          f"observation ({d}) to the action (4)")
    if any(a not in ACTIVATIONS for a in mlp.activations):
        raise ConfigError(where, "activations", f"got {list(mlp.activations)}, expected "
                          + ", ".join(ACTIVATIONS))
    arrays = (*weights, *biases, mlp.obs_mean, mlp.obs_var)
    if not all(np.isfinite(a).all() for a in arrays) or (mlp.obs_var < 0).any():
        raise ConfigError(where, "W0", "the file holds numbers that are not finite (or a "
                          "negative variance)")
    # the clip and epsilon: a NaN, or a negative one, made every command NaN (a controller_error
    # blamed on the flight) or clipped to nothing
    if not 0 < mlp.obs_clip < float("inf"):
        raise ConfigError(where, "obs_clip", f"got {mlp.obs_clip}, expected a finite number > 0")
    if not 0 <= mlp.obs_eps < float("inf") or not (mlp.obs_var + mlp.obs_eps > 0).all():
        raise ConfigError(where, "obs_eps", f"got {mlp.obs_eps}, expected a finite number >= 0 "
                          "with obs_var + obs_eps > 0")
    if mlp.base not in BASES:
        raise ConfigError(where, "base", f"got {mlp.base!r}, expected one of "
                          + ", ".join(repr(b) for b in BASES))
    for name, g in (("base_kp", mlp.base_kp), ("base_kd", mlp.base_kd)):
        if not (g.shape == (3,) and np.isfinite(g).all() and (g >= 0).all()):
            raise ConfigError(where, name, f"got {g.tolist()}, expected 3 finite numbers >= 0")
    if not 0 < mlp.residual_scale < float("inf"):
        raise ConfigError(where, "residual_scale", f"got {mlp.residual_scale}, expected a "
                          "finite number > 0")
    if mlp.base:  # gains left to their zero default: a residual on no PD at all
        for name in ("base_kp", "base_kd"):
            if name not in data:
                raise ConfigError(where, name, f"missing from the file, expected with base = "
                                  f"{mlp.base!r}")
        if not (mlp.base_kp > 0).all():
            raise ConfigError(where, "base_kp", f"got {mlp.base_kp.tolist()}, expected 3 "
                              "numbers > 0 with base = 'pd' (a zero gain leaves its axis to "
                              "the correction alone)")
    if mlp.mode != "attitude" or mlp.lookahead:
        raise ConfigError(where, "mode", f"got mode {mlp.mode!r} with {mlp.lookahead} "
                          "look-ahead points: a controller flies mode 'attitude' without "
                          "look-ahead (it sees its tick's reference only)")
    return mlp


def provenance(file: str) -> dict:
    """The training provenance recorded in the policy ``file`` (JSON)."""
    return json.loads(load(file).provenance)


def describe(file: str) -> str:
    """What the policy of ``file`` is, in words: a correction on the PD learned by the
    algorithm its provenance names (the words before any bracket: "the PD plus ..." is not a
    policy learned from scratch, and says so), or a policy learned from scratch."""
    mlp = load(file)
    try:
        algorithm = str(json.loads(mlp.provenance).get("algorithm", "")).split(" (")[0].strip()
    except (ValueError, AttributeError):
        algorithm = ""
    by = f" by {algorithm}" if algorithm else ""
    if mlp.base == "pd":
        return f"the PD plus a correction learned{by}" if algorithm else \
            "the PD plus a learned correction"
    return f"a policy learned from scratch{by}"


def _policy_file(v: str) -> bool:
    """A readable policy file (or the shipped one's name)."""
    if not isinstance(v, str) or not v:
        return False
    try:
        load(v)
    except ConfigError:
        return False
    return True


@dataclass(frozen=True)
class PolicyParams:
    file: str = param(SHIPPED, "the policy: a .npz path, or 'ars' (the shipped one)",
                      _policy_file, "a readable quadmfc-policy .npz (layout "
                      f"{LAYOUT_VERSION}, mode attitude, no look-ahead) or 'ars'",
                      per_flight=False)
    action_scale: float = param(1.0, "scales the policy's actions (a residual policy's "
                                "learned correction) before their mapping to thrust and tilt "
                                "(1: as trained), -", positive, "a positive number")
    trim: bool = param(True, "subtract the policy's output at rest on its reference (then it "
                       "asks exactly the hover thrust and no tilt there); false: as trained")


def _at_rest(yaw: float) -> np.ndarray:
    """(1, d) the observation at rest on the reference at ``yaw`` (rad), level, the last
    action 0."""
    o = np.zeros((1, BASE_SIZE + 4))
    o[0, 6], o[0, 9] = np.cos(yaw / 2), np.sin(yaw / 2)
    return o


class Policy:
    """A learned policy (numpy MLP, .npz; the shipped ars: the PD plus a learned correction)."""

    Params = PolicyParams

    def __init__(self, params: PolicyParams, setup: Setup):
        self.mlp = load(params.file)
        scale = np.asarray(params.action_scale, dtype=float)
        self.scale = scale[:, None] if scale.ndim == 1 else scale
        self.trim, self.setup = bool(params.trim), setup
        self.offset: tuple[float, np.ndarray] | None = None  # (yaw, the action at rest there)
        self.last = np.zeros((setup.n, 4))

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        self.last = np.zeros((self.setup.n, 4))

    def update(self, meas: Measurement, ref: Reference) -> Command:
        obs = observation(meas.pos, meas.vel, meas.quat, meas.omega, ref, [], self.last)
        mlp, s = self.mlp, self.setup
        a = mlp.act(obs)
        if self.trim:
            if self.offset is None or self.offset[0] != ref.yaw:
                self.offset = (ref.yaw, mlp.act(_at_rest(ref.yaw)))
            a = a - self.offset[1]
        a = a * self.scale
        if mlp.base:  # the PD's law plus the scaled correction (at rest the law's action is 0)
            a = pd_action(obs, mlp.base_kp, mlp.base_kd, s.tilt_max_rad) + mlp.residual_scale * a
        a = np.clip(a, -1.0, 1.0)
        self.last = a
        return attitude_command(a, s.nominal_mass_kg, s.tilt_max_rad, ref.yaw)
