"""Record the fixed-seed runs of `tests/cli/test_fixed_seed.py` again, for the names given (prefixes),
after a shipped model changed: the same argv, the same recorded statistics' keys; the other records are
kept as they are. `python tests/data/record_fixed_seed.py pm-` (what the PointMaze records of 2026-12-24
were made with)."""

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from cmctd.cluster.cli import main

DATA = Path(__file__).parent


def read_records() -> tuple[dict, dict[str, np.ndarray]]:
    """The recorded runs (argv, steps, statistics) and their plans and executed paths, by name."""
    runs = json.loads((DATA / "fixed_seed_runs.json").read_text())
    with np.load(DATA / "fixed_seed_runs.npz", allow_pickle=False) as f:
        return runs, {k: f[k] for k in f.files}


def record(prefixes: list[str]) -> None:
    runs, arrays = read_records()
    for name, want in runs.items():
        if not any(name.startswith(p) for p in prefixes):
            continue
        with tempfile.TemporaryDirectory() as out:
            code = main([*want["argv"], "--out", out])
            got = json.loads(next(Path(out).glob("*.json")).read_text())
        arrays = {k: v for k, v in arrays.items() if not k.startswith(name + "/")}
        arrays.update({f"{name}/plan{i}": np.asarray(p) for i, p in enumerate(got["plan"])})
        arrays[f"{name}/executed"] = np.asarray(got["executed"])
        want.update(plans=len(got["plan"]), steps=got["steps"], success=code == 0,
                    stats={k: got["stats"].get(k) for k in want["stats"]})
        print(f"{name}: {want['steps']} steps, {want['stats']}")
    (DATA / "fixed_seed_runs.json").write_text(json.dumps(runs, indent=1) + "\n")
    np.savez_compressed(DATA / "fixed_seed_runs.npz", **arrays)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: python tests/data/record_fixed_seed.py NAME_PREFIX [NAME_PREFIX ...]")
    record(sys.argv[1:])
