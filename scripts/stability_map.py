"""The iPD's stability map (issue 9): lambda against the position-loop rate, flown and
predicted, on z (lambda_z) and on x/y (lambda_x = lambda_y).

    python scripts/stability_map.py                       # docs/stability-map.png + the table
    python scripts/stability_map.py --out map.png --rates 50 100

For each rate (a divisor of the 500 Hz attitude loop) and axis it flies two batches of the
``hover`` scenario from hover with a 5 cm step, 5 s, one flight per lambda
(:func:`quadmfc.studies.stability.fly_lambdas`): a coarse map (+-50 % around the prediction, for the
figure) and a fine one (+-10 %, spacing 0.5 %) whose smallest lambda above which every flight
is stable is the measured boundary. The predictions are :mod:`quadmfc.studies.stability`'s.
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quadmfc.studies.stabilitymap import AXES, figure, measure, table  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "stability-map.png")
    ap.add_argument("--rates", type=int, nargs="+", default=[50, 100, 250])
    args = ap.parse_args()
    results = {axis: measure(axis, args.rates) for axis in AXES}
    for axis, measured in results.items():
        print(table(axis, measured))
        print()
    figure(results, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
