"""Benchmark: the blendshape solve (``fdtools retarget solve``) on the ICT head, frames per second.

The weights of the real Live Link Face take (``livelinkface/S07-001.csv``, 2028 rows) are evaluated on
the ICT Face Model (``ictface/``, 26719 vertices, 53 ARKit shapes) and solved back, timing apart:
  * project: the frames' offsets projected onto the channels' shapes (one pass over the vertices);
  * solve: the batched active-set bounded least squares (and ADMM when --smooth is set);
with the closed-loop error (max |solved - original| over the observable channels) beside each run,
clean and with Gaussian vertex noise. Data are in memory; store reading is not timed.

Run:  OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_solve.py [--data ../shared/data] [--repeat 3] [--noise 0,0.01] [--smooth 0,1]
      [--channels arkit52|shapes] [--per-channel]
Target (issue 21): >= 1000 frames/s for 53 shapes on 2 cores (project + solve).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from fdtools.basis import BlendshapeSolver, SolveOptions, bind_channels, read_basis
from fdtools.retarget.namesets import get_name_set


def live_link_weights(path: Path, names: list[str]) -> np.ndarray:
    """The take's blendshape columns in ``names`` order (PascalCase LLF header, matched by spelling)."""
    from fdtools.retarget.matching import columns_by_name

    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], rows[1:]
    values = np.array([[float(v) for v in r[2:]] for r in body], np.float32)
    columns = columns_by_name(header[2:], names)
    return np.where(columns >= 0, values[:, np.maximum(columns, 0)], 0.0).astype(np.float32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--noise", default="0,0.01", help="vertex noise sd, basis units (cm for ICT), comma-separated")
    parser.add_argument("--smooth", default="0", help="--smooth values, comma-separated")
    parser.add_argument("--per-channel", action="store_true", help="also print each channel's max and mean error")
    parser.add_argument("--channels", default="shapes", choices=("shapes", "arkit52"),
                        help="shapes: solve the 53 ICT expression shapes themselves; arkit52: ARKit channels (L/R-split shapes tied)")
    args = parser.parse_args()
    basis = read_basis(args.data / "ictface")
    arkit = list(get_name_set("arkit52").names)
    truth = live_link_weights(args.data / "livelinkface" / "S07-001.csv", arkit)
    if args.channels == "shapes":
        expressions = json.loads((args.data / "ictface" / "vertex_indices.json").read_text())["expressions"]
        basis = basis.subset(expressions)
        truth = bind_channels(arkit, basis).shape_weights(truth)
    names = list(basis.names) if args.channels == "shapes" else arkit
    rng = np.random.default_rng(0)
    for smooth in [float(s) for s in args.smooth.split(",")]:
        solver = BlendshapeSolver(basis, names, options=SolveOptions(smooth=smooth))
        observable = solver.observable
        clean = basis.evaluate(solver.binding.shape_weights(truth)).reshape(len(truth), -1)
        for noise in [float(s) for s in args.noise.split(",")]:
            frames = clean + rng.normal(0.0, noise, clean.shape).astype(np.float32) if noise else clean
            best_project = best_solve = np.inf
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                projected, sq = solver.project(frames)
                t1 = time.perf_counter()
                weights, report = solver.solve(projected, sq)
                t2 = time.perf_counter()
                best_project, best_solve = min(best_project, t1 - t0), min(best_solve, t2 - t1)
            err = np.abs(weights - truth)[:, observable]
            n = len(frames)
            print(f"smooth {smooth:g} noise {noise:g}: {n} frames x {basis.n_vertices} vertices, {int(observable.sum())} channels | "
                  f"project {n / best_project:,.0f} f/s, solve {n / best_solve:,.0f} f/s, both {n / (best_project + best_solve):,.0f} f/s | "
                  f"iterations {report.iterations} (admm {report.admm_iterations}) | error max {err.max():.2e} mean {err.mean():.2e}")
            if args.per_channel:
                solved = [n for n, ok in zip(names, observable) if ok]
                for i in np.argsort(-err.max(axis=0)):
                    print(f"    {solved[i]:<20} max {err[:, i].max():.2e}  mean {err[:, i].mean():.2e}  (truth max {truth[:, observable][:, i].max():.3f})")


if __name__ == "__main__":
    main()
