"""Wall time of a sweep: serial vs 2 local worker processes vs a 2-worker Dask LocalCluster.

All three run in this one process, alternated over ``--repeats`` rounds; the table of
medians and the parallel/serial ratios goes to ``docs/generated/bench_sweep.md``. The CSV
of every parallel run is checked to equal the serial one.

    PYTHONPATH=$PWD python benchmarks/bench_sweep.py [--sweep examples/sweeps/two_link.toml] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

from cyclic_arm.io import atomic_write_bytes
from cyclic_arm.sweep import format_csv, load_sweep, run_sweep
from cyclic_arm.sweep.executors import process_pool

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default=str(ROOT / "examples/sweeps/two_link.toml"))
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    ap.add_argument("--out", default=str(ROOT / "docs/generated/bench_sweep.md"))
    args = ap.parse_args()
    spec = load_sweep(args.sweep)
    n = len(spec.points())
    times: dict[str, list[float]] = {"serial": [], "2 local processes": []}
    cluster = client = None
    if not args.no_dask:
        from distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        client = Client(cluster)
        times["Dask LocalCluster, 2 workers"] = []
    load = [os.getloadavg()[0]]
    try:
        ref = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            ref = format_csv(run_sweep(spec))
            times["serial"].append(time.perf_counter() - t0)
            with process_pool(2) as ex:
                t0 = time.perf_counter()
                rows = run_sweep(spec, executor=ex)
                times["2 local processes"].append(time.perf_counter() - t0)
            assert format_csv(rows) == ref, "process-pool rows differ from the serial run"
            if client is not None:
                t0 = time.perf_counter()
                rows = run_sweep(spec, executor=client.get_executor(pure=False))
                times["Dask LocalCluster, 2 workers"].append(time.perf_counter() - t0)
                assert format_csv(rows) == ref, "Dask rows differ from the serial run"
            load.append(os.getloadavg()[0])
    finally:
        if client is not None:
            client.close()
            cluster.close()
    med = {k: statistics.median(v) for k, v in times.items()}
    lines = [
        f"# Sweep wall time: {Path(args.sweep).name}, {n} runs",
        "",
        f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; "
        f"{args.repeats} alternated rounds in one process; 1-min load average {min(load):.2f}–{max(load):.2f} "
        "(the machine is shared). The local processes are the CLI default (`open_executor`: spawned, one BLAS "
        "thread each); their start-up is included, the cluster's is not.",
        "",
        "| executor | runs [s] | median [s] | min [s] | median ratio | min ratio | per-round ratios |",
        "|---|---|---|---|---|---|---|",
    ]
    best = {k: min(v) for k, v in times.items()}
    for k, v in times.items():
        per_round = ", ".join(f"{x / s:.3f}" for x, s in zip(v, times["serial"], strict=True))
        lines.append(f"| {k} | {', '.join(f'{x:.2f}' for x in v)} | {med[k]:.2f} | {best[k]:.2f} | "
                     f"{med[k] / med['serial']:.3f} | {best[k] / best['serial']:.3f} | {per_round} |")
    lines += ["", "Ratios are parallel/serial wall time: of the medians, of the minima (the rounds least "
              "disturbed by other load), and per round (each parallel run against the serial run just before it)."]
    lines += ["", "Every parallel run's CSV equals the serial run's byte for byte.", ""]
    text = "\n".join(lines)
    atomic_write_bytes(args.out, text.encode())
    print(text)


if __name__ == "__main__":
    main()
