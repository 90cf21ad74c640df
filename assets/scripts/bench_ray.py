#!/usr/bin/env python3
"""Fans `groundstation bench safety` out over a Ray cluster, one task per shard, then merges.

Each task runs `groundstation bench safety --shard K/N --out PART.json ARGS...` on whichever
node Ray gives it and hands the part back; the driver writes the parts into `--parts-dir` and
runs `groundstation bench merge`, whose summary is exactly that of one unsharded run (the
timing column aside). The binary travels through Ray's object store, so the worker nodes need
no copy of the project, only a Linux like the driver's (the release binary links glibc); with
`--shared-binary` each worker runs the driver's path instead (a shared file system).

    # on this machine: a local cluster with as many CPUs as the machine has
    python3 assets/scripts/bench_ray.py --shards 8 -- --flights 100000 --seed 1
    # on a running cluster (`ray start --head` on one node, `ray start --address=HEAD:6379`
    # on the others), from any node of it:
    python3 assets/scripts/bench_ray.py --address auto --shards 64 -- --flights 1000000

Anything after `--` goes to `bench safety` (`--flights`, `--seed`, `--modes`, `--set`); the
driver sets `--shard`, `--out` and `--jobs` itself.
"""

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile

try:
    import ray
except ImportError:
    sys.exit("bench_ray.py needs Ray: python3 -m pip install 'ray==2.61.0'")


@ray.remote
def fly_shard(binary, shard, count, jobs, bench_args):
    """Runs one shard on this worker; returns the part's JSON text. `binary` is the program's
    bytes, or a path valid on every node (`--shared-binary`)."""
    with tempfile.TemporaryDirectory(prefix="groundstation-shard-") as folder:
        if isinstance(binary, str):
            exe = binary
        else:
            exe = os.path.join(folder, "groundstation")
            with open(exe, "wb") as f:
                f.write(binary)
            os.chmod(exe, 0o755)
        part = os.path.join(folder, "part.json")
        command = [exe, "bench", "safety", "--shard", f"{shard}/{count}", "--out", part, "--jobs", str(jobs)]
        done = subprocess.run(command + bench_args, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"shard {shard}/{count} failed ({done.returncode}): {done.stderr.strip()}")
        with open(part, encoding="utf-8") as f:
            return f.read()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shards", type=int, required=True, help="how many slices (tasks)")
    parser.add_argument("--address", help="a running cluster's address (`auto` on one of its nodes); "
                        "without it a local cluster starts")
    parser.add_argument("--local-cpus", type=int, help="CPUs of the local cluster (default: all)")
    parser.add_argument("--cpus-per-shard", type=int, default=1, help="CPUs (and --jobs) per task")
    parser.add_argument("--binary", default="target/release/groundstation", help="the groundstation binary")
    parser.add_argument("--shared-binary", action="store_true",
                        help="the binary's path is valid on every node (a shared file system, or this "
                        "machine's local cluster): run it there instead of shipping it")
    parser.add_argument("--parts-dir", default="bench-parts", help="where the parts are written")
    parser.add_argument("--out", help="also write the merged summaries as JSON")
    parser.add_argument("bench_args", nargs=argparse.REMAINDER, help="-- then bench safety's flags")
    args = parser.parse_args()
    if args.shards < 1:
        parser.error("--shards must be at least 1")
    bench_args = args.bench_args[1:] if args.bench_args[:1] == ["--"] else args.bench_args
    for flag in ("--shard", "--out", "--jobs"):
        if flag in bench_args:
            parser.error(f"{flag} is set by the driver; leave it out after --")
    binary_path = pathlib.Path(args.binary)
    if not binary_path.is_file():
        parser.error(f"--binary {binary_path}: no such file (build it: cargo build --release -p app)")

    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=args.local_cpus, include_dashboard=False)
    binary = str(binary_path.resolve()) if args.shared_binary else ray.put(binary_path.read_bytes())
    task = fly_shard.options(num_cpus=args.cpus_per_shard)
    futures = [task.remote(binary, k, args.shards, args.cpus_per_shard, bench_args)
               for k in range(1, args.shards + 1)]
    parts_dir = pathlib.Path(args.parts_dir)
    parts_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, text in enumerate(ray.get(futures), start=1):
        path = parts_dir / f"part-{k}-of-{args.shards}.json"
        path.write_text(text, encoding="utf-8")
        paths.append(str(path))
    ray.shutdown()
    merge = [str(binary_path), "bench", "merge", *paths] + (["--out", args.out] if args.out else [])
    sys.exit(subprocess.run(merge).returncode)


if __name__ == "__main__":
    main()
