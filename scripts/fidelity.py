"""What two of RotorS's details would change, measured on the bundled scenarios: the rotor
hubs 1 cm above the centre of mass (``rotor_offset_top`` in RotorS's ``hummingbird.xacro``: the
rotor drag then adds its pitching moment) and the whole vehicle's inertia as RotorS composes
it (the body's 0.007, 0.007, 0.012 kg m^2 plus the four rotors: point masses of 0.009 kg at the
hubs and thin discs of radius 0.1 m). The default model keeps neither (the paper's Table I: the
body's inertia, the hubs at the centre's height); this flies each scenario with each
controller on the default model and on the variants and prints the results table's measures.

    python scripts/fidelity.py            # every row of scripts/results.py
    python scripts/fidelity.py square     # only these scenarios

The variants are MJCF files written from the default one by MuJoCo's model editor into a
temporary folder, each flown in a process of its own that points the vehicle module at it
before anything is built: nothing of the package changes. About 4 x the results table's time.
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import sim, vehicle  # noqa: E402
from quadmfc.outputs import metrics  # noqa: E402
from quadmfc.resources import model_path  # noqa: E402
from scripts import results  # noqa: E402

HUB_OFFSET_M = 0.01  # RotorS hummingbird.xacro rotor_offset_top
ROTOR_MASS_KG = 0.009  # RotorS hummingbird mass_rotor
ROTOR_RADIUS_M = 0.1  # RotorS hummingbird radius_rotor


def whole_inertia(body: np.ndarray, hubs: np.ndarray) -> np.ndarray:
    """The body's diagonal inertia plus the rotors': point masses at the hubs (parallel axes)
    and thin discs (I_zz = m r^2 / 2, I_xx = I_yy = m r^2 / 4) about their own centres."""
    m, r = ROTOR_MASS_KG, ROTOR_RADIUS_M
    points = m * np.array([(h[1] ** 2 + h[2] ** 2, h[0] ** 2 + h[2] ** 2, h[0] ** 2 + h[1] ** 2)
                           for h in hubs]).sum(axis=0)
    discs = 4 * m * r**2 * np.array([0.25, 0.25, 0.5])
    return body + points + discs


def variant(folder: Path, hub: bool, inertia: bool) -> Path:
    """The default MJCF with the hubs raised and/or the whole vehicle's inertia."""
    spec = mujoco.MjSpec.from_file(str(model_path()))
    hubs = []
    for i in range(4):
        site = spec.site(f"rotor{i}")
        if hub:
            site.pos = [site.pos[0], site.pos[1], HUB_OFFSET_M]
        hubs.append(np.array(site.pos, dtype=float))
    if inertia:
        body = spec.body(vehicle.BODY)
        body.inertia = whole_inertia(np.array(body.inertia, dtype=float), np.array(hubs))
    path = folder / f"quadrotor-{int(hub)}{int(inertia)}.xml"
    path.write_text(spec.to_xml())
    return path


def fly_variant(hub: bool, inertia: bool, names: list[str]) -> dict[str, dict[str, dict]]:
    """Each scenario by each of its controllers on a variant, in a process of its own (the
    vehicle's constants are read once per process), as {scenario: {controller: metrics}}."""
    code = (f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); from scripts import fidelity; "
            f"print(json.dumps(fidelity.child({hub}, {inertia}, {names!r})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout)


def child(hub: bool, inertia: bool, names: list[str]) -> dict[str, dict[str, dict]]:
    with tempfile.TemporaryDirectory() as tmp:
        if hub or inertia:
            path = variant(Path(tmp), hub, inertia)
            vehicle.model_path = lambda: path  # read by build_model, before any flight
        print(f"hubs raised {hub}, whole inertia {inertia}: inertia "
              f"{vehicle.default().inertia_kgm2}, hubs {vehicle.default().geometry.positions_m[0]}",
              file=sys.stderr)
        out = {}
        for name in names:
            s = scenario.load(name)
            out[name] = {c: metrics.compute(sim.fly(s, c)) for c in s.controllers}
        return out


def main() -> int:
    names = sys.argv[1:] or list(dict.fromkeys(r[0] for r in results.ROWS))
    variants = {"default": (False, False), "hubs +1 cm": (True, False),
                "whole inertia": (False, True), "both": (True, True)}
    flown = {label: fly_variant(*v, names) for label, v in variants.items()}
    controllers = results.columns()
    print("| scenario | measure | model | " + " | ".join(f"`{c}`" for c in controllers) + " |")
    print("|---|---|---|" + "---|" * len(controllers))
    for name, metric, axis, text, _ in results.ROWS:
        if name not in names:
            continue
        for label in variants:
            row = flown[label][name]
            cells = [f"{row[c][metric][axis]:.3g}" if c in row and row[c][metric][axis]
                     is not None else "-" for c in controllers]
            print(f"| `{name}` | {text} | {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
