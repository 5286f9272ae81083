"""Where the vehicle model and the bundled scenarios live.

From a checkout they are ``models/`` and ``scenarios/`` at the repository root; a wheel carries
the same folders as ``quadmfc/data/`` (see pyproject's force-include), so a non-editable install
run from any folder finds them.
"""

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    for base in (_PACKAGE / "data", _PACKAGE.parent):
        if (base / name).is_dir():
            return base / name
    raise FileNotFoundError(f"quadmfc's {name}/ folder is missing from {_PACKAGE}")


# The airframes, by the scenario's ``vehicle`` key: each an MJCF in ``models/``.
MODELS = {"hummingbird": "quadrotor.xml", "crazyflie": "crazyflie.xml"}
DEFAULT_VEHICLE = "hummingbird"


def model_path(vehicle: str = DEFAULT_VEHICLE) -> Path:
    """The MJCF of ``vehicle`` (a key of :data:`MODELS`): the hummingbird's is
    ``models/quadrotor.xml``."""
    return _data_dir("models") / MODELS[vehicle]


def scenarios_dir() -> Path:
    """The folder of bundled scenario TOML files."""
    return _data_dir("scenarios")


def policy_path(name: str) -> Path:
    """A shipped policy file, ``policies/NAME.npz`` (the package's own data)."""
    return _PACKAGE / "data" / "policies" / f"{name}.npz"
