"""Where the Ray back end's start-up goes: embedded Ray, the model server, and the tree actors one by one.

    python benchmarks/startup.py [--maze giant] [--trees 71] [--concurrency 0,8] [--repeats 1]

For each worker start-up concurrency (0: Ray's default, the machine's CPU count; otherwise
`RAY_worker_maximum_startup_concurrency`), in a fresh embedded Ray per run (a subprocess): seconds to
`ray.init`, to the model server's first answer (its model loaded), and to each tree actor's first
answer (the times when 25 / 50 / 75 / 100 % of them were up), as the back end's own `prepare` records
them (`cmctd.actors.ray_backend.RayBackend.startup`). Prints JSON lines and a table; medians over
`--repeats`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

RUN = r"""
import json, sys, time
t0 = time.perf_counter()
from functools import partial
from cmctd.cluster.composers import ray_backend
from cmctd.diffusion.model_server import load_server
maze, trees = sys.argv[1], int(sys.argv[2])
t_import = time.perf_counter() - t0
backend = ray_backend(partial(load_server, maze), trees)
backend.prepare()
s = backend.startup
shift = lambda t: t_import + t  # noqa: E731  (from the script's start)
print(json.dumps({"imports": t_import, "ray_init": shift(s.connected_s), "server_up": shift(s.servers_up_s),
                  "trees_up": [shift(t) for t in s.trees_up_s]}))
backend.close()
"""


def one_run(maze: str, trees: int, concurrency: int) -> dict:
    env = dict(os.environ)
    if concurrency:
        env["RAY_worker_maximum_startup_concurrency"] = str(concurrency)
    out = subprocess.run([sys.executable, "-c", RUN, maze, str(trees)], env=env, capture_output=True, text=True,
                         timeout=900)
    if out.returncode != 0:
        raise SystemExit(f"error: start-up run failed: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maze", default="giant")
    p.add_argument("--trees", type=int, default=71, help="tree actors (default 71: giant's Distributed Composer)")
    p.add_argument("--concurrency", default="0", help="worker start-up concurrencies to compare, e.g. 0,8")
    p.add_argument("--repeats", type=int, default=1)
    args = p.parse_args()
    rows = []
    for c in [int(x) for x in args.concurrency.split(",")]:
        runs = [one_run(args.maze, args.trees, c) for _ in range(args.repeats)]
        med = lambda f: statistics.median(f(r) for r in runs)  # noqa: E731
        q = lambda r, frac: r["trees_up"][max(0, int(round(frac * len(r["trees_up"]))) - 1)]  # noqa: E731
        row = {"concurrency": c or "default", "trees": args.trees, "imports_s": med(lambda r: r["imports"]),
               "ray_init_s": med(lambda r: r["ray_init"]), "server_up_s": med(lambda r: r["server_up"]),
               **{f"trees_{int(100 * f)}pct_s": med(lambda r, f=f: q(r, f)) for f in (0.25, 0.5, 0.75, 1.0)}}
        print(json.dumps(row), flush=True)
        rows.append(row)
    print(f"\n{'concurrency':>11} {'imports':>8} {'ray.init':>9} {'server up':>10} "
          f"{'25% trees':>10} {'50%':>7} {'75%':>7} {'all trees':>10}   (seconds from start)")
    for r in rows:
        print(f"{str(r['concurrency']):>11} {r['imports_s']:>8.1f} {r['ray_init_s']:>9.1f} {r['server_up_s']:>10.1f} "
              f"{r['trees_25pct_s']:>10.1f} {r['trees_50pct_s']:>7.1f} {r['trees_75pct_s']:>7.1f} "
              f"{r['trees_100pct_s']:>10.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
