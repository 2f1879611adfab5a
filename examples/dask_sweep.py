#!/usr/bin/env python3
"""Run a `vbi sweep` as shards on a dask.distributed cluster and merge them into one envelope.

    python examples/dask_sweep.py --workers 2 --shards 8 --out envelope.csv -- \\
        --train hslm-a1..a10 --speeds 140:420:2.5 --bridge-file bridge.json

    python examples/dask_sweep.py --scheduler tcp://scheduler:8786 --vbi /opt/vbi/bin/vbi \\
        --shards 200 --out envelope.csv -- --train hslm-a1..a10 --speeds 140:420:2.5 --bridges line.csv

Everything after `--` is passed to `vbi sweep`. Each dask task runs `vbi sweep ... --shard I/N
--threads T` on a worker and returns the shard's JSON Lines text; the files named in the sweep
arguments (train files, bridge files and lists, scenarios) are read here and sent with the task,
so the workers need only the `vbi` binary (the same version) at `--vbi` (default: $VBI_BIN or
`vbi` on their PATH) and no shared file system. Without `--scheduler` a LocalCluster with
`--workers` single-threaded worker processes runs on this machine. The client writes the shards
to `--keep DIR` (default: a temporary folder) and runs `vbi sweep --merge`, which checks that the
shards belong to one sweep, each once, and writes the same CSV (and plot, summary) as the unsharded
run, byte for byte.
"""

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def ship_files(args):
    """(rewritable args, {item: bytes}) for every comma item of an argument that names a file."""
    files = {}
    for a in args:
        for item in a.split(","):
            if item and not item.startswith("-") and Path(item).is_file():
                files[item] = Path(item).read_bytes()
    return files


def run_shard(vbi, args, files, index, count, threads):
    """Runs one shard on a worker; returns its JSON Lines text (raises with vbi's one-line error)."""
    with tempfile.TemporaryDirectory(prefix="vbi-shard-") as d:
        local = {}
        for k, (item, data) in enumerate(sorted(files.items())):
            p = Path(d) / f"{k}_{Path(item).name}"
            p.write_bytes(data)
            local[item] = str(p)
        rewritten = [",".join(local.get(i, i) for i in a.split(",")) for a in args]
        cmd = [vbi, "sweep", *rewritten, "--shard", f"{index}/{count}", "--threads", str(threads)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"shard {index}/{count}: {r.stderr.strip()}")
        return r.stdout


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if "--" in argv:
        k = argv.index("--")
        own, sweep_args = argv[:k], argv[k + 1:]
    else:
        own, sweep_args = argv, []
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scheduler", help="address of a running dask scheduler (default: a LocalCluster)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--shards", type=int, default=0, help="number of shards (default: 2 per worker thread)")
    ap.add_argument("--threads", type=int, default=1, help="threads of each shard's vbi process")
    ap.add_argument("--vbi", default=os.environ.get("VBI_BIN", "vbi"), help="vbi binary on the workers")
    ap.add_argument("--local-vbi", help="vbi binary here, for the merge (default: --vbi)")
    ap.add_argument("--keep", help="folder for the shard files (default: temporary)")
    ap.add_argument("--out", help="envelope CSV of the whole sweep")
    ap.add_argument("--plot", help="envelope figure (SVG)")
    a = ap.parse_args(own)
    if not sweep_args:
        ap.error("give the vbi sweep arguments after `--`")
    for bad in ("--shard", "--merge", "--out", "--plot"):
        if bad in sweep_args:
            ap.error(f"{bad} after `--` is set by this script")
    if a.workers < 1 or a.threads < 1 or a.shards < 0:
        ap.error("--workers and --threads must be >= 1, --shards >= 0")

    from dask.distributed import Client, LocalCluster

    cluster = None
    if a.scheduler:
        client = Client(a.scheduler)
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        n = a.shards or 2 * max(1, sum(client.nthreads().values()))
        files = ship_files(sweep_args)
        futures = [client.submit(run_shard, a.vbi, sweep_args, files, i, n, a.threads,
                                 pure=False, key=f"vbi-sweep-shard-{i}-of-{n}")
                   for i in range(1, n + 1)]
        texts = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

    with tempfile.TemporaryDirectory(prefix="vbi-sweep-") as tmp:
        folder = Path(a.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        for i, t in enumerate(texts, start=1):
            p = folder / f"shard_{i:05d}_of_{n}.jsonl"
            p.write_text(t)
            paths.append(str(p))
        cmd = [a.local_vbi or a.vbi, "sweep", "--merge", *paths]
        if a.out:
            cmd += ["--out", a.out]
        if a.plot:
            cmd += ["--plot", a.plot]
        r = subprocess.run(cmd)
        return r.returncode


if __name__ == "__main__":
    sys.exit(main())
