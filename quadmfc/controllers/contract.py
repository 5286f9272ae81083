"""The controller contract's quick half: what runs before a kind that is not built in flies.

:func:`ensure_contract` runs :func:`quick_contract` (no MuJoCo, a few milliseconds) and keeps its
findings in a cache; the loop calls it before it builds a controller of such a kind.
:mod:`quadmfc.testing` adds the checks that fly (batch, population, hold) and is where users
run the whole contract on their own controllers; its docstring says what each check asks.

``hover``, ``limits`` and ``direction`` call the controller directly; ``batch`` and
``population`` do too here, on synthetic measurement sequences (a batch of three against each
row alone, bit for bit; for ``population`` with per-flight parameters and nominal masses
stacked as (n,) / (n, 3) arrays as :func:`quadmfc.flight.stacking.stack_params` does). A
``batch`` or ``population`` failure refuses to fly (ConfigError, exit 2); the others warn
(:class:`ContractWarning`). A controller that raises or returns a malformed command on the
synthetic input is left to the flight, which ends with status ``controller_error`` and says
where. Results are cached by the kind, the controller's code
(:func:`quadmfc.controllers.fingerprint`) and quadmfc's version in ``$QUADMFC_CACHE_DIR``, else
``$XDG_CACHE_HOME/quadmfc``, else ``~/.cache/quadmfc`` (an unwritable folder: no cache).
``QUADMFC_NO_CONTRACT_CHECK=1`` (or ``fly(..., contract=False)``) skips the check.
"""

import contextlib
import hashlib
import json
import os
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadmfc import __version__, contracts, controllers
from quadmfc.flight.vehicle import G, default
from quadmfc.schema import ConfigError

MEASURED = ("pos", "vel", "euler", "quat", "omega", "specific_force")

CACHE_ENV = "QUADMFC_CACHE_DIR"


SKIP_ENV = "QUADMFC_NO_CONTRACT_CHECK"


def default_setup(n: int) -> contracts.Setup:
    """The setup of a batch of ``n`` hummingbirds at 100 Hz (position) and 500 Hz (attitude)."""
    v = default()
    return contracts.Setup(n=n, dt=0.01, attitude_dt=0.002, nominal_mass_kg=v.mass_kg,
                             inertia_kgm2=v.inertia_kgm2, tilt_max_rad=0.5,
                             thrust_max_n=4 * v.thrust_max_n)


def _at_rest(t: float, pos: np.ndarray) -> contracts.Measurement:
    n = len(pos)
    return contracts.Measurement(t, pos, np.zeros((n, 3)), np.zeros((n, 3)),
                                   np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.zeros((n, 3)),
                                   np.tile([0.0, 0.0, G], (n, 1)))


def make(kind: str, n: int):
    """The class of ``kind`` and one of its controllers with default parameters, for ``n``
    flights."""
    cls = controllers.resolve(kind)
    return cls, cls(cls.Params(), default_setup(n))


def _ref(pos) -> contracts.Reference:
    return contracts.Reference(np.asarray(pos, dtype=float), np.zeros(3), np.zeros(3), 0.0)


def check_hover(kind: str) -> None:
    m = default().mass_kg
    for n in (1, 5):
        cls, ctrl = make(kind, n)
        pos = np.tile([0.0, 0.0, 1.0], (n, 1))
        ctrl.reset(pos, np.zeros((n, 3)), np.full(n, m * G))
        for k in range(3):
            cmd = ctrl.update(_at_rest(k * 0.01, pos), _ref([0.0, 0.0, 1.0]))
            assert cmd.thrust.shape == (n,), "thrust must be (n,)"
            assert cmd.attitude.shape == (n, 3), "attitude must be (n, 3)"
            assert cmd.acceleration.shape == (n, 3), "acceleration must be (n, 3)"
            np.testing.assert_allclose(cmd.thrust, m * G, rtol=1e-9,
                                       err_msg="at rest on the reference: hover thrust")
            np.testing.assert_allclose(cmd.attitude, 0.0, atol=1e-12,
                                       err_msg="at rest on the reference: level")
            np.testing.assert_allclose(cmd.acceleration, 0.0, atol=1e-9,
                                       err_msg="at rest on the reference: no acceleration")
            for sig in getattr(cls, "DIAGNOSTICS", ()):
                assert cmd.diagnostics[sig.name].shape == (n, *sig.shape), sig.name


def check_limits(kind: str) -> None:
    _, ctrl = make(kind, 2)
    pos = np.array([[50.0, -50.0, -50.0], [-50.0, 50.0, 50.0]])
    ctrl.reset(pos, np.zeros((2, 3)), np.full(2, default().mass_kg * G))
    cmd = ctrl.update(_at_rest(0.0, pos), _ref([0.0, 0.0, 0.0]))
    setup = default_setup(2)
    assert np.all(np.hypot(cmd.attitude[:, 0], cmd.attitude[:, 1]) <= setup.tilt_max_rad + 1e-12)
    assert np.all((cmd.thrust >= 0) & (cmd.thrust <= setup.thrust_max_n))


def check_direction(kind: str) -> None:
    _, ctrl = make(kind, 1)
    m = default().mass_kg
    pos = np.array([[0.0, 0.0, 1.0]])
    ctrl.reset(pos, np.zeros((1, 3)), np.array([m * G]))
    cmd = ctrl.update(_at_rest(0.0, pos), _ref([1.0, 1.0, 2.0]))
    assert cmd.attitude[0, 1] > 0, "a reference ahead in +x needs pitch > 0"
    assert cmd.attitude[0, 0] < 0, "a reference ahead in +y needs roll < 0"
    assert cmd.thrust[0] > m * G, "a reference above needs more than the hover thrust"


def scaled(params, factor: float):
    """``params`` with every per-flight numeric field scaled by ``factor``."""
    from dataclasses import fields, replace

    from quadmfc.flight.population import per_flight_param

    changes = {}
    for f in fields(params):
        if per_flight_param(params, f.name):
            v = getattr(params, f.name)
            changes[f.name] = (tuple(x * factor for x in v) if isinstance(v, tuple)
                               else type(v)(v * factor))
    return replace(params, **changes)


ELEMENTWISE = ("compute with parameters and setup values elementwise: an (n,) gain needs "
               "`gain[:, None] * e` against an (n, 3) error (quadmfc.controllers.common.column)")


TICKS = 20  # synthetic position ticks per quick check


class ContractWarning(UserWarning):
    """A controller failed a quick contract check that does not stop it flying."""


@dataclass(frozen=True)
class Finding:
    """A quick check that failed: its name, what was wrong (one line), and whether it only
    raised or returned a malformed command (``raised``: left to the flight to report)."""

    check: str
    message: str
    raised: bool = False

    @property
    def refuses(self) -> bool:
        """A batch or population identity failure: the flights could not be trusted."""
        return self.check in ("batch", "population") and not self.raised


def _synthetic(n: int) -> tuple[list[contracts.Measurement], list[contracts.Reference]]:
    """``TICKS`` measurements of ``n`` flights near a hover at 1 m, each row its own (seeded,
    so the same every time), and a reference moving along x (world ENU)."""
    from quadmfc.flight.attitude import quat_from_euler

    rng = np.random.default_rng(2024)
    dt, m, rows = 0.01, [], []
    for k in range(TICKS):
        euler = rng.normal(0.0, 0.05, (n, 3))
        rows.append((k * dt, rng.normal([0.0, 0.0, 1.0], 0.3, (n, 3)),
                     rng.normal(0.0, 0.3, (n, 3)), euler, quat_from_euler(euler),
                     rng.normal(0.0, 0.2, (n, 3)), rng.normal([0.0, 0.0, G], 0.5, (n, 3))))
    for row in rows:
        arrays = []
        for a in row[1:]:
            a.flags.writeable = False
            arrays.append(a)
        m.append(contracts.Measurement(row[0], *arrays))
    refs = [contracts.Reference(np.array([0.05 * k * dt, 0.0, 1.0]), np.array([0.05, 0, 0]),
                                  np.zeros(3), 0.0) for k in range(TICKS)]
    return m, refs


def _rows(meas: contracts.Measurement, i: int) -> contracts.Measurement:
    from dataclasses import replace

    return replace(meas, **{f: getattr(meas, f)[i : i + 1] for f in MEASURED})


def _drive(cls, params, setup: contracts.Setup, meas, refs) -> list[contracts.Command]:
    """The commands of a controller built with ``params`` and ``setup``, reset at the first
    measurement with the hover thrust, then updated on each; AssertionError ``malformed:`` on
    a command of a wrong shape."""
    ctrl = cls(params, setup)
    n = setup.n
    ctrl.reset(np.array(meas[0].pos), np.array(meas[0].vel),
               np.full(n, default().mass_kg * G))
    check = controllers.CommandCheck(n, getattr(cls, "DIAGNOSTICS", ()))
    out = []
    for m, r in zip(meas, refs, strict=True):
        cmd = ctrl.update(m, r)
        problem = check.shape(cmd)
        if problem is not None:
            raise _Malformed(problem)
        out.append(cmd)
    return out


class _Malformed(Exception):
    """A malformed command on the synthetic input."""


def _compare(together, alone, i: int, what: str) -> None:
    """Flight ``i``'s commands in the batch against the flight's commands alone."""
    for k, (a, b) in enumerate(zip(together, alone, strict=True)):
        fields = [("thrust", a.thrust, b.thrust), ("attitude", a.attitude, b.attitude),
                  ("acceleration", a.acceleration, b.acceleration)]
        fields += [(f"diagnostics[{name!r}]", a.diagnostics[name], b.diagnostics[name])
                   for name in a.diagnostics]
        for name, x, y in fields:
            if not np.array_equal(x[i], y[0], equal_nan=True):
                raise AssertionError(
                    f"flight {i} of a batch of 3 ({what}) is not bit-identical to the same "
                    f"flight alone: Command.{name} at tick {k} is {np.asarray(x[i]).tolist()} "
                    f"against {np.asarray(y[0]).tolist()} alone; {ELEMENTWISE}")


def _in_batch(cls, params_of, setup_of, what: str) -> None:
    """Each of three flights alone, then the three in one batch: bit-identical commands."""
    meas, refs = _synthetic(3)
    alone = [_drive(cls, params_of(i), setup_of(i), [_rows(m, i) for m in meas], refs)
             for i in range(3)]
    try:
        together = _drive(cls, params_of(None), setup_of(None), meas, refs)
    except (_Malformed, *controllers.CONTAINED) as err:
        summary = str(err) if isinstance(err, _Malformed) else controllers.error_summary(err)
        raise AssertionError(f"in a batch of 3 ({what}) it fails where each flight alone "
                             f"flies: {summary}; {ELEMENTWISE}") from None
    for i in range(3):
        _compare(together, alone[i], i, what)


def _quick_setup(n: int, mass=None, tilt=None) -> contracts.Setup:
    from dataclasses import replace

    setup = default_setup(n)
    return replace(setup, nominal_mass_kg=setup.nominal_mass_kg if mass is None else mass,
                   tilt_max_rad=setup.tilt_max_rad if tilt is None else tilt)


def quick_batch(kind: str) -> None:
    """Three flights with other measurements in one batch, each as alone (no MuJoCo)."""
    cls = controllers.resolve(kind)
    params = cls.Params()
    _in_batch(cls, lambda i: params, lambda i: _quick_setup(1 if i is not None else 3),
              "other measurements")


def quick_population(kind: str) -> None:
    """Three flights with other numeric parameters, nominal masses and tilt limits in one
    batch (stacked as a sweep stacks them), each as alone (no MuJoCo)."""
    from quadmfc.flight.stacking import stack_params

    cls = controllers.resolve(kind)
    base = cls.Params()
    params = [scaled(base, f) for f in (1.0, 0.8, 1.2)]
    masses = default().mass_kg * np.array([1.0, 1.05, 1.1])
    tilts = np.array([0.5, 0.4, 0.45])
    _in_batch(cls, lambda i: stack_params(params) if i is None else params[i],
              lambda i: _quick_setup(3, masses, tilts) if i is None
              else _quick_setup(1, float(masses[i]), float(tilts[i])),
              "other parameters, nominal masses and tilt limits")


QUICK: dict[str, Callable[[str], None]] = {
    "hover": check_hover, "limits": check_limits, "direction": check_direction,
    "batch": quick_batch, "population": quick_population,
}


def quick_contract(kind: str) -> tuple[Finding, ...]:
    """The quick checks (:data:`QUICK`) the controller ``kind`` fails, none if it passes."""
    cls = controllers.resolve(kind)
    meas, refs = _synthetic(3)
    try:  # first: does it run at all on the synthetic input?
        _drive(cls, cls.Params(), _quick_setup(3), meas, refs)
    except _Malformed as err:
        return (Finding("hover", str(err), raised=True),)
    except controllers.CONTAINED as err:
        return (Finding("hover", controllers.error_summary(err), raised=True),)
    out = []
    for name, check in QUICK.items():
        try:
            check(kind)
        except AssertionError as err:
            out.append(Finding(name, " ".join(str(err).split())))
        except (_Malformed, *controllers.CONTAINED) as err:
            summary = str(err) if isinstance(err, _Malformed) else controllers.error_summary(err)
            out.append(Finding(name, f"the controller raised {summary}"))
    return tuple(out)


def cache_dir() -> Path:
    """Where the quick contract's results are kept: ``$QUADMFC_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/quadmfc``, else ``~/.cache/quadmfc``."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "quadmfc"


def cache_file(kind: str) -> Path | None:
    """The cache entry of ``kind``'s quick contract (None if its code cannot be identified):
    named by the kind, its code's fingerprint and quadmfc's version."""
    controllers.resolve(kind)  # imported first: the fingerprint is of the code that flies
    code = controllers.fingerprint(kind)
    if code is None:
        return None
    key = json.dumps({"kind": kind, "code": code, "quadmfc": __version__})
    return cache_dir() / f"contract-{hashlib.sha256(key.encode()).hexdigest()[:32]}.json"


CACHE_MAX_BYTES = 1 << 16  # a cache entry is a few hundred bytes; anything bigger is not ours


def _read_cache(path: Path) -> tuple[Finding, ...] | None:
    try:
        if not path.is_file():  # missing, a folder, a FIFO that would block: check again
            return None
        with path.open("rb") as f:
            items = json.loads(f.read(CACHE_MAX_BYTES + 1)[:CACHE_MAX_BYTES].decode("utf-8"))
        return tuple(Finding(str(c), str(m), bool(r)) for c, m, r in items)
    except (OSError, ValueError, TypeError):
        return None  # unreadable or garbage: check again


def _write_cache(path: Path, findings: tuple[Finding, ...]) -> None:
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".contract-")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump([[x.check, x.message, x.raised] for x in findings], f)
        os.replace(tmp, path)
    except OSError:  # an unwritable or full cache folder means no caching, never an error
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


_DONE: dict[str, tuple[Finding, ...]] = {}  # kind -> findings, warned once per process


def ensure_contract(kind: str) -> tuple[Finding, ...]:
    """The quick contract of ``kind`` (cached), before flying it: ConfigError if a ``batch``
    or ``population`` check fails, a :class:`ContractWarning` for each other failure (once per
    process). Nothing with ``QUADMFC_NO_CONTRACT_CHECK=1``."""
    if os.environ.get(SKIP_ENV) == "1":
        return ()
    path = cache_file(kind)
    memo = f"{kind}\0{path}"
    findings = _DONE.get(memo)
    if findings is None:
        findings = _read_cache(path) if path is not None else None
        if findings is None:
            findings = quick_contract(kind)
            if path is not None:
                _write_cache(path, findings)
        _DONE[memo] = findings
        for f in findings:
            if not f.refuses and not f.raised:
                warnings.warn(f"{kind}: contract check {f.check!r} failed: {f.message}",
                              ContractWarning, stacklevel=2)
    for f in findings:
        if f.refuses:
            raise ConfigError(kind, "", f"contract check {f.check!r} failed: {f.message} (to "
                              f"fly it anyway: {SKIP_ENV}=1)")
    return findings

