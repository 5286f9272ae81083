"""The iPD's stability map: the stable lambdas against the position-loop rate, flown and
predicted (:mod:`quadmfc.studies.stability`), on z (lambda_z) and on x/y (lambda_x = lambda_y).

For each rate (a divisor of the 500 Hz attitude loop) and axis, :func:`measure` flies two
batches of the ``hover`` scenario from hover with a 5 cm step, 5 s, one flight per lambda
(:func:`quadmfc.studies.stability.fly_lambdas`): a coarse map (+-50 % around the prediction, for the
figure) and a fine one (+-10 %, spacing 0.5 %) whose smallest lambda above which every flight
is stable is the measured boundary. ``python scripts/stability_map.py`` draws
``docs/stability-map.png``; ``quadmfc report`` puts the map in the report.
"""

from pathlib import Path

import numpy as np

from quadmfc.studies import stability as st

AXES = {"z": (st.GAINS_Z, 1.0 / st.MASS_KG, st.z_axis), "xy": (st.GAINS_XY, 1.0, st.xy_axis)}
DIVISORS = np.array([25, 50, 100, 125, 250, 500])  # of the 500 Hz attitude loop


def predictions(axis: str, rates: np.ndarray, steps: bool = True) -> dict[str, np.ndarray]:
    """lambda_min (and lambda_max) per rate, by model; ``steps``: also the models with MuJoCo's
    1 ms steps and the lagged ones (rates dividing 500 Hz only: the attitude loop's)."""
    (kp, kd, _), a, make = AXES[axis]
    h = 1.0 / np.asarray(rates, dtype=float)
    lo = {
        "notes (a/2)": st.notes_bounds(h, kp, kd, a)[0],
        "lag-free (Jury)": st.lag_free_bounds(h, kp, kd, a)[0],
        "lambda_max, lag-free": st.lag_free_bounds(h, kp, kd, a)[1],
    }
    if steps:
        lo["lag, continuous"] = st.lambda_bounds(make(physics_dt=None), kp, kd, h)[0]
        lo["lag, 1 ms steps"], lo["lambda_max, lag"] = st.lambda_bounds(make(), kp, kd, h)
        lo["tau_up"] = st.lambda_bounds(make(st.TAU_UP_S), kp, kd, h)[0]
        lo["tau_down"] = st.lambda_bounds(make(st.TAU_DOWN_S), kp, kd, h)[0]
    return lo


def measure(axis: str, rates) -> dict:
    """Per rate: a coarse flown map (+-50 % around the prediction) and the flown boundary (the
    smallest lambda above which every flight of a 0.5 % grid is stable)."""
    out = {}
    for rate in rates:
        predicted = predictions(axis, np.array([rate]))["lag, 1 ms steps"][0]
        coarse = predicted * np.geomspace(0.5, 1.5, 31)
        stable_coarse, _ = st.fly_lambdas(axis, rate, coarse)
        fine = predicted * (1 + 0.005 * np.arange(-20, 21))
        stable_fine, _ = st.fly_lambdas(axis, rate, fine)
        out[rate] = {"coarse": (coarse, stable_coarse),
                     "measured": st.measured_lambda_min(stable_fine, fine)}
    return out


def table(axis: str, measured: dict) -> str:
    """The measured boundaries beside the predictions, as a Markdown table."""
    rates = np.array(sorted(measured))
    p = predictions(axis, rates)
    name = "lambda_z" if axis == "z" else "lambda_xy"
    lines = [f"| {name}: rate | notes a/2 | lag-free (Jury) | lag, continuous | lag, 1 ms steps "
             "[tau_up, tau_down] | measured | measured / predicted | lambda_max lag-free, lag |",
             "|---|---|---|---|---|---|---|---|"]
    for i, rate in enumerate(rates):
        m = measured[rate]["measured"]
        pred = p["lag, 1 ms steps"][i]
        lines.append(
            f"| {rate} Hz | {p['notes (a/2)'][i]:.3f} | {p['lag-free (Jury)'][i]:.3f} | "
            f"{p['lag, continuous'][i]:.3f} | {pred:.3f} [{p['tau_up'][i]:.3f}, "
            f"{p['tau_down'][i]:.3f}] | {m:.3f} | {m / pred:.3f} | "
            f"{p['lambda_max, lag-free'][i]:.0f}, {p['lambda_max, lag'][i]:.0f} |")
    return "\n".join(lines)


def figure(results: dict, out: Path) -> Path:
    """The map: the predicted boundaries against the rate, the flown points of ``results``
    (axis -> :func:`measure`'s), saved to ``out`` (PNG or SVG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    from quadmfc.outputs.plots import save

    fig = Figure(figsize=(11, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    smooth = np.geomspace(25, 500, 60)
    for ax, (axis, measured) in zip(axes, results.items(), strict=True):
        p_smooth = predictions(axis, smooth, steps=False)
        p_steps = predictions(axis, DIVISORS)
        ax.plot(smooth, p_smooth["notes (a/2)"], ":", color="0.5", label="notes: a/lambda < 2")
        ax.plot(smooth, p_smooth["lag-free (Jury)"], "--", color="0.2",
                label="lag-free, exact (Jury)" if axis == "z" else
                "ideal inner loop, exact (Jury)")
        ax.plot(DIVISORS, p_steps["lag, continuous"], "s-", color="tab:blue", ms=3, alpha=0.6,
                label="with lag (mean tau), continuous plant" if axis == "z" else
                "attitude loop + lag (mean tau), continuous plant")
        ax.fill_between(DIVISORS, p_steps["tau_up"], p_steps["tau_down"], color="tab:orange",
                        alpha=0.2, label="with lag, tau_up .. tau_down, 1 ms steps")
        ax.plot(DIVISORS, p_steps["lag, 1 ms steps"], "o-", color="tab:orange", ms=3,
                label="with lag (mean tau), MuJoCo's 1 ms steps")
        for rate, r in measured.items():
            lams, stable = r["coarse"]
            ax.scatter(np.full(stable.sum(), rate), lams[stable], marker="o", s=10,
                       color="tab:green", zorder=3)
            ax.scatter(np.full((~stable).sum(), rate), lams[~stable], marker="x", s=10,
                       color="tab:red", zorder=3)
            ax.scatter([rate], [r["measured"]], marker="_", s=300, color="k", zorder=4)
        ax.scatter([], [], marker="o", color="tab:green", s=10, label="flown: stable")
        ax.scatter([], [], marker="x", color="tab:red", s=10, label="flown: diverged")
        ax.scatter([], [], marker="_", color="k", s=100, label="flown boundary (0.5 %)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("position-loop rate, Hz")
        ax.set_ylabel("lambda_z (m/s^2 per N)" if axis == "z" else "lambda_x = lambda_y")
        ax.set_title("z (k_p 8.3, k_d 4.6)" if axis == "z" else
                     "x/y (k_p 6.7, k_d 11.5, attitude loop 40 rad/s)")
        ax.set_xticks([25, 50, 100, 250, 500], ["25", "50", "100", "250", "500"])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.legend(fontsize=7, loc="lower right" if axis == "z" else "upper left")
    fig.suptitle("The iPD's stable lambdas lie above the lines (lambda_min); stable region: "
                 "lambda_min < lambda < lambda_max (tens to hundreds, off the plot)", fontsize=9)
    return save(fig, out, dpi=130)
