"""The vector environment's throughput against ``quadmfc.fly`` on the same batch.

    python benchmarks/envs.py                     # 1024 environments, hover in the air, 2 s
    python benchmarks/envs.py --n 64 --seconds 5
    python benchmarks/envs.py --falling 0.25      # a quarter of them fall, crash, start again

Both fly ``n`` flights of the same scenario for the same ticks: ``fly`` with the PD, the vector
environment (``quadmfc/Track-v0``, mode ``attitude``) with the hover action (a constant: the
policy's own cost is not counted), from ``reset`` to the last step; no flight ends early, so the
episodes stay in one batch. With ``--falling F`` a share F of the environments cut their thrust
(each by its own amount, so that they crash at different times and start again one by one,
Gymnasium's autoreset): the batch then splits into the Loops of the flights reset at each step,
and the script also says how many Loops fly at the end. The figure is the median over
``--rounds`` of each, in flight ticks per second of CPU time, and their ratio (environment /
fly).
"""

import argparse
import statistics
import time

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=1024)
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--falling", type=float, default=0.0,
                   help="share of the environments that fall and crash (default 0)")
    args = p.parse_args()

    import gymnasium

    import quadmfc
    import quadmfc.envs

    over = ["start.on_floor=false", "start.position_m=[0,0,1]", "disturbance=[]",
            f"duration_s={args.seconds}"]
    s = quadmfc.load("hover", over)
    ticks = int(round(args.seconds * s.rates.position_hz))
    env = gymnasium.make_vec(quadmfc.envs.ID, num_envs=args.n,
                             vectorization_mode="vector_entry_point", scenario="hover",
                             overrides=over)
    action = np.zeros((args.n, 4))
    falling = np.flatnonzero(np.arange(args.n) < args.falling * args.n)
    # thrust (1 + a0) x the weight: each sinks at its own rate, so each crashes at its own time
    action[falling, 0] = -0.3 - 0.6 * np.arange(len(falling)) / max(len(falling), 1)

    def fly() -> None:
        quadmfc.fly(s, "pd", n=args.n, seeds=list(range(args.n)))

    def episodes() -> None:
        env.reset(seed=0)
        for _ in range(ticks):
            env.step(action)

    rates = {}
    for name, run in (("fly", fly), ("env", episodes)):
        times = []
        for _ in range(args.rounds):
            c0 = time.process_time()
            run()
            times.append(time.process_time() - c0)
        rates[name] = args.n * ticks / statistics.median(times)
        print(f"{name}: {rates[name]:,.0f} flight ticks per CPU second "
              f"(median of {args.rounds}, {args.n} flights x {ticks} ticks)", flush=True)
    if len(falling):
        print(f"batches flying at the end: {len(env._eps.cohorts)} "
              f"({len(falling)} environments falling)")
    print(f"environment / fly: {rates['env'] / rates['fly']:.2f}")


if __name__ == "__main__":
    main()
