#!/usr/bin/env python3
"""Times a criterion benchmark of two commits side by side, alternating runs, on this machine.

    python3 tools/ab_bench.py OLD NEW --bench plant --filter plant/simplified_tick_1ms --runs 5

Both revisions are resolved first (a typo fails before anything builds). Each commit is
checked out into a temporary git worktree and its bench binary built there (`cargo bench
--bench NAME --no-run`), into one target directory for both, so that the dependencies build
once: `--target-dir`, else `$CARGO_TARGET_DIR`, else a temporary one. A shared target
directory keeps the last build's binaries in its `release/` folder, compiled with paths into
a worktree that is gone by then. The two bench binaries then run in turn, OLD, NEW, OLD, NEW,
... (`--runs` times each, `--warm-up-time` and `--measurement-time` passed to criterion, its
saved results kept in the temporary directory, not in the checkout), so that whatever the
shared machine does in the meantime falls on both. `--filter` is criterion's (a regular
expression): every benchmark it matches runs, and the first one's estimate is the one
timed, so give one that matches one benchmark. Printed: a markdown table with the minimum and
the median of criterion's middle estimate per commit, the ratio of the medians, the load
average before and after, and every run. The worktrees are removed at the end, also after a
failure, Ctrl-C or SIGTERM (their paths are compiled into the binaries: a bench that reads
`hil-config/` only runs while they exist).

Speed comparisons in docs/performance.md are made this way; timings on a shared VM vary
between nights, so only a ratio measured in one such run carries over.
"""
import argparse
import json
import os
import re
import shutil
import signal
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


def run(cmd, **kw):
    """`subprocess.run(cmd, check=True, text=True, **kw)`, with the command in a process group
    of its own that is killed whole if this script is interrupted or terminated (cargo's
    rustc processes included, which killing cargo alone would leave running)."""
    with subprocess.Popen(cmd, text=True, start_new_session=True, **kw) as p:
        try:
            out, _ = p.communicate()
        except BaseException:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            raise
    if p.returncode != 0:
        raise subprocess.CalledProcessError(p.returncode, cmd)
    return subprocess.CompletedProcess(cmd, p.returncode, out)


def git(repo, *args):
    return run(["git", "-C", repo, *args], stdout=subprocess.PIPE).stdout.strip()


def bench_executable(cargo_json, bench):
    """The bench target `bench`'s executable in `cargo --message-format json` output."""
    for line in cargo_json.splitlines():
        try:
            msg = json.loads(line)
        except json.JSONDecodeError:
            continue
        t = msg.get("target", {})
        if (msg.get("reason") == "compiler-artifact" and t.get("name") == bench
                and "bench" in t.get("kind", []) and msg.get("executable")):
            return msg["executable"]
    return None


def build(tree, label, commit, target, bench, work):
    """Builds `bench` in the worktree `tree` and copies its binary out; returns the copy."""
    print(f"ab_bench: building {bench} at {label} ({commit}) ...", file=sys.stderr, flush=True)
    out = run(["cargo", "bench", "--bench", bench, "--no-run", "--message-format", "json"],
              cwd=tree, env={**os.environ, "CARGO_TARGET_DIR": target},
              stdout=subprocess.PIPE).stdout
    exe = bench_executable(out, bench)
    if exe is None:
        sys.exit(f"ab_bench: no executable for bench {bench} at {label}")
    copy = os.path.join(work, f"{bench}-{label}")
    shutil.copy2(exe, copy)  # the next build overwrites the target's copy
    return copy


def time_runs(bins, a, work):
    """Runs the binaries in turn `a.runs` times each; criterion's estimates in ns per label."""
    env = {**os.environ, "CRITERION_HOME": os.path.join(work, "criterion")}
    runs = {label: [] for label in bins}
    for i in range(a.runs):
        for label, (commit, exe) in bins.items():
            out = subprocess.run(
                [exe, "--bench", a.filter, "--warm-up-time", a.warm_up_time,
                 "--measurement-time", a.measurement_time, "--noplot", "--color", "never"],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True).stdout
            ns = middle_ns(out)
            if ns is None:
                sys.exit(f"ab_bench: {label}: no criterion estimate for {a.filter!r}:\n{out}")
            runs[label].append(ns)
            print(f"ab_bench: run {i + 1}/{a.runs} {label} ({commit}): {ns:.2f} ns",
                  file=sys.stderr, flush=True)
    return runs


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
    if a.runs < 1:
        sys.exit("ab_bench: --runs must be at least 1")
    repo = git(os.getcwd(), "rev-parse", "--show-toplevel")
    commits = {}
    for label, rev in (("old", a.old), ("new", a.new)):
        try:
            commits[label] = git(repo, "rev-parse", "--verify", "--short", f"{rev}^{{commit}}")
        except subprocess.CalledProcessError:
            sys.exit(f"ab_bench: {label} = {rev!r} is not a commit of {repo}")
    work = tempfile.mkdtemp(prefix="ab_bench-")
    try:
        target = os.path.abspath(a.target_dir) if a.target_dir else os.path.join(work, "target")
        bins = {}
        for label, commit in commits.items():
            tree = os.path.join(work, label)
            git(repo, "worktree", "add", "--detach", tree, commit)
            bins[label] = (commit, build(tree, label, commit, target, a.bench, work))
        before = load()
        runs = time_runs(bins, a, work)
        after = load()
        med = {label: statistics.median(v) for label, v in runs.items()}
        print(f"`{a.bench}` `{a.filter}`, {a.runs} alternating runs each, "
              f"load {before} before, {after} after:\n")
        print("| commit | min, ns | median, ns | median / old's | runs, ns |")
        print("|---|---|---|---|---|")
        for label, v in runs.items():
            rev = a.old if label == "old" else a.new
            print(f"| {label}: {rev} ({bins[label][0]}) | {min(v):.2f} | {med[label]:.2f} | "
                  f"{med[label] / med['old']:.3f} | {', '.join(f'{x:.2f}' for x in v)} |")
    finally:
        for label in ("old", "new"):
            tree = os.path.join(work, label)
            if os.path.isdir(tree):
                subprocess.run(["git", "-C", repo, "worktree", "remove", "--force", tree],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        shutil.rmtree(work, ignore_errors=True)
        subprocess.run(["git", "-C", repo, "worktree", "prune"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)


def on_sigterm(_signum, _frame):
    # raised inside main(): its `finally` removes the worktrees, as after Ctrl-C
    raise KeyboardInterrupt


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, on_sigterm)
    try:
        main()
    except subprocess.CalledProcessError as e:
        # git's or cargo's own message is already on stderr above this line
        sys.exit(f"ab_bench: `{' '.join(map(str, e.cmd))}` failed (exit code {e.returncode})")
    except KeyboardInterrupt:
        sys.exit("ab_bench: interrupted or terminated (the worktrees are removed)")
