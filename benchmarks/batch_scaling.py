"""Batch rendering throughput: one plain process against Dask workers (pyraster.batch).

200 views by default: 4 meshes (the shared bunny, armadillo, Spot and teapot when ../shared has
them, else procedural ones) from 50 cameras each (10 azimuths x 5 elevations), colour, linear
depth and triangle ids at 512x512, Phong. Each configuration renders the same jobs into a folder
of its own, after a warm-up pass of a few views (imports, kernels from the disk cache, meshes),
so that the rates compare steady states; cluster start-up is timed apart. The files of every
configuration must be the same bytes.

    python benchmarks/batch_scaling.py [--views-per-mesh 50] [--size 512] [--rounds 1]
"""
from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

from pyraster import batch, scene

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"
SHARED_MESHES = ("stanford-bunny.obj", "armadillo.obj", "spot_triangulated.obj", "teapot.obj")
OUTPUTS = ("color", "depth_linear", "triangle_id")


def meshes() -> dict:
    if all((SHARED / m).is_file() for m in SHARED_MESHES):
        return {Path(m).stem: str(SHARED / m) for m in SHARED_MESHES}
    return {"torus": scene.torus(1.0, 0.35, 256, 128), "sphere": scene.uv_sphere(256, 128),
            "cube": scene.cube(), "plane": scene.plane(2.0, 64)}


def jobs(per_mesh: int, size: int) -> list[batch.Job]:
    elevations = (-30.0, -10.0, 10.0, 30.0, 50.0)
    n_az = -(-per_mesh // len(elevations))  # enough azimuths for per_mesh views
    cams = [batch.Orbit(360.0 * a / n_az, e, 2.5) for e in elevations for a in range(n_az)][:per_mesh]
    return [batch.Job(mesh=m, output=f"{name}/view_{k:03d}", camera=c, outputs=OUTPUTS, size=(size, size))
            for name, m in meshes().items() for k, c in enumerate(cams)]


def warm_jobs(all_jobs: list[batch.Job]) -> list[batch.Job]:
    """Two views of each mesh: imports, kernels and meshes loaded before the timed run."""
    by_mesh: dict = {}
    for j in all_jobs:
        by_mesh.setdefault(str(j.output).split("/")[0], []).append(j)
    return [j for js in by_mesh.values() for j in js[:2]]


def run_here(all_jobs, warm, out: Path, threads: int) -> dict:
    import numba

    numba.set_num_threads(threads)
    batch.render(warm, outdir=out / "warm", workers=0, resume=False, progress=False)
    t0 = time.perf_counter()
    m = batch.render(all_jobs, outdir=out / "run", workers=0, resume=False, progress=False)
    return {"wall": time.perf_counter() - t0, "manifest": m, "start": 0.0, "threads": 1}


def run_dask(all_jobs, warm, out: Path, workers: int, threads: int) -> dict:
    import distributed

    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        start = time.perf_counter() - t0
        batch.render(warm, client, outdir=out / "warm", resume=False, progress=False, numba_threads=threads)
        t0 = time.perf_counter()
        m = batch.render(all_jobs, client, outdir=out / "run", resume=False, progress=False,
                         numba_threads=threads)
        wall = time.perf_counter() - t0
        noop = noop_overhead(client, 400)
    return {"wall": wall, "manifest": m, "start": start, "threads": workers, "noop": noop}


def _noop(x):
    return x


def noop_overhead(client, n: int) -> float:
    """Seconds of one worker thread per empty task (submit, schedule, run, result)."""
    client.gather(client.map(_noop, range(20), pure=False))
    t0 = time.perf_counter()
    client.gather(client.map(_noop, range(n), pure=False))
    return (time.perf_counter() - t0) * sum(client.nthreads().values()) / n


CONFIGS = (("one plain process, 2 Numba threads", None, 2), ("one plain process, 1 Numba thread", None, 1),
           ("Dask, 1 worker x 1 Numba thread", 1, 1), ("Dask, 2 workers x 1 Numba thread", 2, 1),
           ("Dask, 1 worker x 2 Numba threads", 1, 2))


def measure(all_jobs, warm, rounds: int, root: Path) -> tuple[list, bool]:
    """Per configuration, its best round (the least disturbed by other work on the machine) and
    every round's views/s; whether all configurations wrote the same bytes. Configurations take
    turns within a round, so that a busy spell spreads over them."""
    runs: dict[str, list] = {name: [] for name, _, _ in CONFIGS}
    shas = []
    for k in range(rounds):
        for i, (name, workers, threads) in enumerate(CONFIGS):
            out = root / f"{k}-{i}"
            r = run_here(all_jobs, warm, out, threads) if workers is None else \
                run_dask(all_jobs, warm, out, workers, threads)
            m = r["manifest"]
            assert m.failed == 0, m.failures[:1]
            r["vps"] = len(all_jobs) / r["wall"]
            r["per_job"] = sum(e["seconds"] for e in m.entries) / len(all_jobs)
            shas.append([e["sha256"] for e in m.entries])
            runs[name].append(r)
            shutil.rmtree(out, ignore_errors=True)
    return [(name, max(rs, key=lambda r: r["vps"]), [r["vps"] for r in rs]) for name, rs in runs.items()], \
        all(x == shas[0] for x in shas)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--views-per-mesh", type=int, default=50)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--rounds", type=int, default=1, help="runs of each configuration; the best is shown")
    args = ap.parse_args()
    all_jobs = jobs(args.views_per_mesh, args.size)
    root = Path(tempfile.mkdtemp(prefix="pyraster-batch-bench-"))
    load0 = os.getloadavg()
    try:
        rows, same = measure(all_jobs, warm_jobs(all_jobs), args.rounds, root)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    load1 = os.getloadavg()
    one_worker = rows[2][1]["vps"]
    n = len(all_jobs)
    print(f"# pyraster batch bench: {n} views ({', '.join(meshes())}), {'+'.join(OUTPUTS)}, "
          f"{args.size}x{args.size}, phong")
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python "
          f"{platform.python_version()}; load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    extra = "".join(f" --{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                    if v != ap.get_default(k))
    print(f"# command: python benchmarks/batch_scaling.py{extra}")
    print(f"# files identical in every configuration and round: {same}")
    print()
    print("| configuration | views/s (best) | x 1 worker | every round | s per view in the job | "
          "overhead per view ms | cluster start s | empty task ms |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r, every in rows:
        # worker-thread time not spent inside jobs, per view: scheduling, transfers, idle tail
        overhead = (r["wall"] * r["threads"] / n - r["per_job"]) * 1000
        noop = f"{r['noop'] * 1000:.1f}" if "noop" in r else "-"
        start = f"{r['start']:.1f}" if r["start"] else "-"
        rounds = ", ".join(f"{v:.2f}" for v in every)
        print(f"| {name} | {r['vps']:.2f} | {r['vps'] / one_worker:.2f} | {rounds} | {r['per_job']:.3f} | "
              f"{overhead:.1f} | {start} | {noop} |")


if __name__ == "__main__":
    main()
