#!/usr/bin/env python3
"""What bounds a hot loop on this machine's core: one iteration traced, then a pipeline model.

    python3 tools/tick_mca.py BENCH_BINARY --function 'SimplifiedModel as .*Plant>::step' \\
        --bench-filter plant/simplified_tick_1ms

Timings on a shared VM vary by a factor of two between minutes (docs/performance.md, sessions
12-14), and this guest exposes no performance counters. A pipeline model does not vary: it
says how many cycles an iteration takes on a given core, and why, from the instructions the
loop executes. This tool

1. runs a criterion bench binary (built with debug info, as `cargo bench --no-run` builds it)
   under gdb, stops at the entry of `--function` after `--skip` calls, and single-steps
   `--steps` instructions (gdb, Debian's `gdb` package);
2. cuts the instructions into iterations at each entry of the function and keeps the most
   common one: the loop's steady path, its taken branches included and its untaken code out;
3. rewrites it for llvm-mca (Debian's `llvm` package): branch targets become one label; a
   call becomes a push (its return address's store and the stack pointer's update: llvm-mca
   models a call as 100 cycles of latency, which would serialise everything that touches
   the stack after it); and a slot that the iteration loads from memory into an xmm register
   before it stores it from one (the model's state, carried to the next iteration) is carried
   in a spare general-purpose register instead, so that the model sees the dependency that
   store-to-load forwarding carries on the core (llvm-mca assumes loads and stores never
   alias). Stack slots stay memory, and so do integer slots (the bench's step counter);
4. runs `llvm-mca -mcpu=MCPU` (Zen 3 by default: this VM's host) and prints the instructions
   per iteration, the cycles per iteration, the dispatch stalls by cause and, with
   `--critical`, the critical sequence llvm-mca found.

`--without REGEX` (repeatable) drops the matching instructions before the model runs: a
what-if of code that does not exist yet ("the tick without its record's stores"), to be built
and timed before anything is claimed. `--save-trace FILE` keeps the iteration; `--trace FILE`
models a saved one without gdb. A model is not a measurement: it ignores the caches, the
branch predictor and the host, and its figures are cycles, not time. The figures quoted in
docs/performance.md say which they are.

`--self-test` checks the cutting and the rewriting on a fixture (no gdb, no llvm-mca).
"""
import argparse
import collections
import re
import shutil
import subprocess
import sys
import tempfile

# gdb's `x/i $pc`: `=> 0x5555557125a0 <sym+12>:\tmovsd  0x28(%rdx),%xmm1`
GDB_LINE = re.compile(r"^=> (0x[0-9a-f]+)(?: <[^>]*>)?:\s+(.*)$")
SPARE_GPRS = ["r8", "r9", "r10", "r11", "r13", "r15", "rbp", "r12", "r14"]
# A plain move between an xmm register and memory: the mnemonic and its operands.
MOVE = re.compile(r"^(movsd|movq|movupd|movapd|movups|movaps|movdqa|movdqu)\s+(.+)$")


def operands(text):
    """An instruction's operands, split at the commas outside parentheses."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch == "("
        depth -= ch == ")"
        if ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    return out + [cur.strip()]


def uses_register(text, reg):
    """Whether `text` names the 64-bit register `reg` or one of its parts (%r8d, %ebp, ...)."""
    if reg.startswith("r") and reg[1:].isdigit():
        names = [reg, reg + "d", reg + "w", reg + "b"]
    else:  # rbp: %ebp, %bp, %bpl (the only legacy name among the spares)
        base = reg[1:]
        names = [reg, "e" + base, base, base + "l"]
    return any(re.search(rf"%{n}\b", text) for n in names)


def parse_gdb(text):
    """(address, instruction) per stepped instruction of gdb's output, in order."""
    out = []
    for line in text.splitlines():
        m = GDB_LINE.match(line.strip())
        if m:
            out.append((int(m.group(1), 16), " ".join(m.group(2).split())))
    return out


def one_iteration(steps, entry):
    """The most common run of instructions from one entry of the function to the next."""
    starts = [i for i, (a, _) in enumerate(steps) if a == entry]
    segs = [tuple(ins for _, ins in steps[a:b]) for a, b in zip(starts, starts[1:])]
    if not segs:
        raise SystemExit("tick_mca: the function was entered fewer than twice; raise --steps")
    seg, n = collections.Counter(segs).most_common(1)[0]
    return list(seg), len(segs), n


def for_mca(instructions):
    """The iteration as llvm-mca input, and the slots carried in registers."""
    out = []
    for ins in instructions:
        ins = re.sub(r"\s*<[^>]*>", "", ins)
        ins = re.sub(r"\s*#.*$", "", ins).strip()
        ins = re.sub(r"^(j[a-z]+)(\s+\*?\S+)?$", r"\1 L0", ins)
        ins = re.sub(r"^call[q]?\s+.*$", "pushq %rax", ins)
        out.append(ins)
    text = "\n".join(out)
    free = [r for r in SPARE_GPRS if not uses_register(text, r)]
    loads, stores = collections.defaultdict(list), collections.defaultdict(list)
    for i, ins in enumerate(out):
        m = MOVE.match(ins)
        ops = operands(m.group(2)) if m else []
        if len(ops) != 2:
            continue
        src, dst = ops
        if "(%" in src and dst.startswith("%xmm") and "%rsp" not in src:
            loads[src].append(i)
        if "(%" in dst and src.startswith("%xmm") and "%rsp" not in dst:
            stores[dst].append(i)
    carried, left = [], []
    for slot in sorted(stores, key=lambda s: stores[s][0]):
        if slot not in loads or min(loads[slot]) > max(stores[slot]):
            continue
        if not free:
            left.append(slot)
            continue
        reg = free.pop(0)
        for i in loads[slot]:
            out[i] = f"movq %{reg},{operands(MOVE.match(out[i]).group(2))[1]}"
        for i in stores[slot]:
            out[i] = f"movq {operands(MOVE.match(out[i]).group(2))[0]},%{reg}"
        carried.append((slot, reg))
    for slot in left:
        sys.stderr.write(f"tick_mca: no spare register left: {slot} stays memory\n")
    return "L0:\n" + "\n".join(out) + "\n", carried


def trace(binary, function, bench_filter, skip, steps):
    """The stepped instructions of the bench and the function's entry address."""
    nm = subprocess.run(["nm", "-C", binary], capture_output=True, text=True, check=True)
    pat = re.compile(function)
    hits = [l.split(None, 2) for l in nm.stdout.splitlines() if pat.search(l)]
    hits = [h for h in hits if len(h) == 3 and h[1] in "tT"]
    if len(hits) != 1:
        names = ", ".join(h[2] for h in hits[:5]) or "none"
        raise SystemExit(f"tick_mca: --function {function!r} matches {len(hits)} functions ({names})")
    offset = int(hits[0][0], 16)
    base = 0x555555554000  # gdb loads a PIE here with address randomisation off
    cmds = [
        "set pagination off", "set confirm off", "set disable-randomization on",
        "set disassembly-flavor att",
        f"starti --bench {bench_filter} --warm-up-time 0.1 --measurement-time 0.1 > /dev/null",
        f"break *{base + offset:#x}", "continue", f"ignore 1 {skip}", "continue",
        "set $n = 0", f"while $n < {steps}", "x/i $pc", "stepi", "set $n = $n + 1", "end",
        "kill", "quit",
    ]
    with tempfile.NamedTemporaryFile("w", suffix=".gdb") as f:
        f.write("\n".join(cmds) + "\n")
        f.flush()
        sys.stderr.write(f"tick_mca: stepping {steps} instructions of {binary} under gdb...\n")
        r = subprocess.run(["gdb", "-q", "-batch", "-x", f.name, binary],
                           capture_output=True, text=True)
    steps = parse_gdb(r.stdout)
    if not steps:
        err = (r.stderr.strip() or r.stdout.strip())[-600:]
        raise SystemExit(f"tick_mca: gdb stepped nothing in {binary} (exit {r.returncode}): {err}")
    return steps, base + offset


def model(src, mcpu, iterations, critical):
    """llvm-mca's report of `src` and the figures read from it."""
    args = ["llvm-mca", f"-mcpu={mcpu}", f"-iterations={iterations}", "-noalias=true",
            "-dispatch-stats"] + (["-bottleneck-analysis"] if critical else [])
    r = subprocess.run(args, input=src, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"tick_mca: llvm-mca failed: {r.stderr.strip()[:400]}")
    rep = r.stdout
    known = ("found a call", "found a return", "call instructions are not",
             "program counter updates")
    for line in r.stderr.splitlines():
        if line.strip() and not any(k in line for k in known):
            sys.stderr.write(f"llvm-mca: {line}\n")
    its = int(re.search(r"Iterations:\s+(\d+)", rep).group(1))
    figs = {
        "instructions": int(re.search(r"Instructions:\s+(\d+)", rep).group(1)) // its,
        "cycles_per_iteration": int(re.search(r"Total Cycles:\s+(\d+)", rep).group(1)) / its,
        "stalls": {m.group(1): float(m.group(2)) for m in
                   re.finditer(r"^(\w+)\s+- .*?:\s+\d+\s+\(([\d.]+)%\)", rep, re.M)},
    }
    return figs, rep


def self_test():
    """The cutting and the rewriting, on a fixture of two iterations of a tiny loop."""
    body = [
        "movsd  0x8(%rsi),%xmm0",        # 0: carried (loaded, then stored below)
        "movsd  0x20(%rsp),%xmm2",       # 1: a stack slot loaded and stored: stays memory
        "addsd  %xmm1,%xmm0",
        "mov    0x30(%r8),%eax",         # 3: %r8 is in use, so the slot goes to %r9
        "movsd  %xmm0,0x8(%rsi)",        # 4: the carried slot's store
        "movsd  %xmm2,0x20(%rsp)",
        "movsd  %xmm0,0x10(%rsi)",       # 6: stored, then loaded: not carried
        "movsd  0x10(%rsi),%xmm3",
        "movsd  (%rsi,%rax,8),%xmm4",    # 8: an indexed slot, loaded then stored: carried whole
        "movsd  %xmm4,(%rsi,%rax,8)",
        "call   *0x20(%rax)",            # 10: a push, not llvm-mca's 100-cycle call
        "jne    0x10 <f>",
    ]
    gdb = "\n".join(
        f"=> {0x10 + 4 * k:#x} <f+{4 * k}>:\t{ins}" for k, ins in enumerate(body)
    )
    gdb = "\n".join([gdb, gdb, "=> 0x10 <f>:\tmovsd  0x8(%rsi),%xmm0"])
    steps = parse_gdb(gdb)
    assert len(steps) == 2 * len(body) + 1, steps
    seg, n, alike = one_iteration(steps, 0x10)
    assert (len(seg), n, alike) == (len(body), 2, 2), (seg, n, alike)
    src, carried = for_mca(seg)
    lines = src.splitlines()[1:]
    assert carried == [("0x8(%rsi)", "r9"), ("(%rsi,%rax,8)", "r10")], carried
    assert lines[0] == "movq %r9,%xmm0" and lines[4] == "movq %xmm0,%r9", lines
    assert lines[1] == "movsd 0x20(%rsp),%xmm2", "a stack slot stays memory"
    assert lines[5] == "movsd %xmm2,0x20(%rsp)", "a stack slot stays memory"
    assert lines[6:8] == ["movsd %xmm0,0x10(%rsi)", "movsd 0x10(%rsi),%xmm3"], lines
    assert lines[8:10] == ["movq %r10,%xmm4", "movq %xmm4,%r10"], lines
    assert lines[10] == "pushq %rax" and lines[11] == "jne L0", lines
    # every spare register in use (%ebp for %rbp): the carried slot stays memory
    busy = ["mov %r8,%r9", "mov %r10,%r11", "mov %r13,%r15", "mov %ebp,%eax",
            "mov %r12,%r14", "movsd 0x8(%rsi),%xmm0", "movsd %xmm0,0x8(%rsi)"]
    src, carried = for_mca(busy)
    assert carried == [] and "movsd 0x8(%rsi),%xmm0" in src, (carried, src)
    print("tick_mca: self-test passed")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("binary", nargs="?", help="a criterion bench binary with debug info")
    ap.add_argument("--function", help="regular expression for the function's demangled name")
    ap.add_argument("--bench-filter", default="plant/simplified_tick_1ms")
    ap.add_argument("--skip", type=int, default=400, help="calls to let pass first (warm-up)")
    ap.add_argument("--steps", type=int, default=1000, help="instructions to step")
    ap.add_argument("--mcpu", default="znver3")
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--without", action="append", default=[], metavar="REGEX")
    ap.add_argument("--critical", action="store_true", help="print the critical sequence")
    ap.add_argument("--trace", help="model a saved iteration instead of tracing")
    ap.add_argument("--save-trace", metavar="FILE")
    ap.add_argument("--self-test", action="store_true")
    a = ap.parse_args()
    if a.self_test:
        return self_test()
    for tool in ["llvm-mca"] + ([] if a.trace else ["gdb", "nm"]):
        if not shutil.which(tool):
            raise SystemExit(f"tick_mca: `{tool}` is not installed (Debian: gdb, llvm, binutils)")
    if a.trace:
        seg = [l.rstrip("\n") for l in open(a.trace) if l.strip()]
    else:
        if not (a.binary and a.function):
            raise SystemExit("tick_mca: give a bench binary and --function (or --trace FILE)")
        steps, entry = trace(a.binary, a.function, a.bench_filter, a.skip, a.steps)
        seg, n, alike = one_iteration(steps, entry)
        sys.stderr.write(f"tick_mca: {n} iterations stepped, {alike} on this path\n")
    if a.save_trace:
        open(a.save_trace, "w").write("\n".join(seg) + "\n")
    for pat in a.without:
        before = len(seg)
        seg = [ins for ins in seg if not re.search(pat, ins)]
        print(f"without {pat!r}: {before - len(seg)} instructions dropped")
    src, carried = for_mca(seg)
    for slot, reg in carried:
        print(f"carried to the next iteration: {slot} (as %{reg})")
    figs, rep = model(src, a.mcpu, a.iterations, a.critical)
    stalls = ", ".join(f"{k} {v:.1f} %" for k, v in figs["stalls"].items() if v > 0) or "none"
    print(f"{a.mcpu}: {figs['instructions']} instructions, "
          f"{figs['cycles_per_iteration']:.1f} cycles per iteration; "
          f"dispatch stalls (share of cycles): {stalls}")
    if a.critical:
        crit = re.search(r"Critical sequence.*?(?=\n\n\S)", rep, re.S)
        print(crit.group(0) if crit else "(llvm-mca found no critical sequence)")


if __name__ == "__main__":
    main()
