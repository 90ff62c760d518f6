#!/usr/bin/env python3
"""Times a criterion benchmark of two commits side by side, alternating runs, on this machine.

    python3 tools/ab_bench.py OLD NEW --bench plant --filter plant/simplified_tick_1ms --runs 5

Each commit is checked out into a temporary git worktree and its bench binary built there
(`cargo bench --bench NAME --no-run`, one target directory for both, `--target-dir` or
`$CARGO_TARGET_DIR`, so that the dependencies build once). The two binaries then run in turn, OLD, NEW, OLD, NEW, ... (`--runs`
times each, `--warm-up-time` and `--measurement-time` passed to criterion), so that whatever
the shared machine does in the meantime falls on both. Printed: a markdown table with the
minimum and the median of criterion's middle estimate per commit, their ratio, the load
average before and after, and every run. The worktrees are removed at the end (their paths
are compiled into the binaries: a bench that reads `hil-config/` only runs while they exist).

Speed comparisons in docs/performance.md are made this way; timings on a shared VM vary
between nights, so only a ratio measured in one such run carries over.
"""
import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

# criterion's estimate line: `time:   [25.605 ns 25.682 ns 25.985 ns]`
TIME = re.compile(r"time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]")
UNIT_NS = {"ps": 1e-3, "ns": 1.0, "us": 1e3, "µs": 1e3, "ms": 1e6, "s": 1e9}


def middle_ns(output):
    """Criterion's middle estimate of the first benchmark in `output`, in ns (None if absent)."""
    m = TIME.search(output)
    if not m:
        return None
    return float(m.group(1)) * UNIT_NS[m.group(2)]


def load():
    with open("/proc/loadavg") as f:
        return f.read().split()[0]


def build(repo, rev, work, target, bench):
    """Checks `rev` out into a worktree under `work` and builds its bench; returns the binary."""
    tree = os.path.join(work, rev.replace("/", "_"))
    subprocess.run(["git", "-C", repo, "worktree", "add", "--detach", tree, rev], check=True,
                   stdout=subprocess.DEVNULL)
    print(f"ab_bench: building {bench} at {rev} ...", file=sys.stderr, flush=True)
    out = subprocess.run(
        ["cargo", "bench", "--bench", bench, "--no-run", "--message-format", "json"],
        cwd=tree, env={**os.environ, "CARGO_TARGET_DIR": target}, check=True,
        stdout=subprocess.PIPE, text=True).stdout
    exe = [m for m in re.findall(r'"executable":"([^"]+)"', out) if f"/{bench}-" in m]
    if not exe:
        sys.exit(f"ab_bench: no executable for bench {bench} at {rev}")
    copy = os.path.join(work, f"{bench}-{rev.replace('/', '_')}")
    shutil.copy2(exe[-1], copy)  # the next build overwrites the target's copy
    return tree, copy


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--bench", required=True, help="the bench target (benches/NAME.rs)")
    ap.add_argument("--filter", required=True, help="criterion's filter: one benchmark")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--warm-up-time", default="0.5")
    ap.add_argument("--measurement-time", default="1")
    ap.add_argument("--target-dir", default=os.environ.get("CARGO_TARGET_DIR"),
                    help="cargo's target directory (default $CARGO_TARGET_DIR, else a "
                    "temporary one: every dependency is then built once more)")
    a = ap.parse_args()
    repo = subprocess.run(["git", "rev-parse", "--show-toplevel"], check=True,
                          stdout=subprocess.PIPE, text=True).stdout.strip()
    work = tempfile.mkdtemp(prefix="ab_bench-")
    trees = []
    try:
        target = a.target_dir or os.path.join(work, "target")
        bins = {}
        for rev in (a.old, a.new):
            tree, exe = build(repo, rev, work, target, a.bench)
            trees.append(tree)
            bins[rev] = exe
        before = load()
        runs = {rev: [] for rev in bins}
        for i in range(a.runs):
            for rev, exe in bins.items():
                out = subprocess.run(
                    [exe, "--bench", a.filter, "--warm-up-time", a.warm_up_time,
                     "--measurement-time", a.measurement_time],
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True).stdout
                ns = middle_ns(out)
                if ns is None:
                    sys.exit(f"ab_bench: {rev}: no criterion estimate for {a.filter!r}:\n{out}")
                runs[rev].append(ns)
                print(f"ab_bench: run {i + 1}/{a.runs} {rev}: {ns:.2f} ns", file=sys.stderr,
                      flush=True)
        after = load()
        med = {rev: statistics.median(v) for rev, v in runs.items()}
        print(f"`{a.bench}` `{a.filter}`, {a.runs} alternating runs each, "
              f"load {before} before, {after} after:\n")
        print("| commit | min, ns | median, ns | median / old | runs, ns |")
        print("|---|---|---|---|---|")
        for rev, v in runs.items():
            ratio = med[rev] / med[a.old]
            print(f"| {rev} | {min(v):.2f} | {med[rev]:.2f} | {ratio:.3f} | "
                  f"{', '.join(f'{x:.2f}' for x in v)} |")
    finally:
        for tree in trees:
            subprocess.run(["git", "-C", repo, "worktree", "remove", "--force", tree],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    try:
        main()
    except subprocess.CalledProcessError as e:
        # git's or cargo's own message is already on stderr above this line
        sys.exit(f"ab_bench: `{' '.join(map(str, e.cmd))}` failed (exit code {e.returncode})")
