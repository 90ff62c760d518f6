#!/usr/bin/env python3
"""One-off check of the README split (issue 8 item 9): nothing of the old README is lost or doubled.

    python3 tools/check-readme-split.py [OLD_COMMIT]   (default 8714448, the last long README)

Every non-empty line of the old README.md must appear as often in the new README.md plus the
moved docs/*.md files (evidence-notes.md excluded: it existed before) as it did in the old one.
Lines in docs/ are compared after the link rewrite the move needed (`](docs/x` -> `](x`). The
lines rewritten on purpose are listed in REWRITTEN and printed; lines the new files add (titles,
introductions, link lines, the new ABI client section) are allowed and counted, and so are
extra code-fence and table-rule lines (they repeat by nature).
"""
import collections
import re
import subprocess
import sys
from pathlib import Path

OLD = sys.argv[1] if len(sys.argv) > 1 else "8714448"
MOVED = ["abi", "configuration", "validation", "realtime", "recording"]
# old line -> why it may be missing (it was rewritten; the new text is in README.md)
REWRITTEN = {
    "- **zero-copy IPC** with a frozen, documented ABI (tables below, a C header and a Python":
        "README: 'tables below' now links docs/abi.md",
    "`cargo bench` and by the `soak` command, whose figures are below.":
        "README: 'figures are below' now links docs/realtime.md and docs/validation.md",
    "docs/              evidence notes (all measured figures and how they were measured), images":
        "README, repository layout: the docs/ line lists the new files",
    "**Model validity** under the real-time server) and stop at the first non-finite or":
        "validation.md: the cross-reference links realtime.md",
    "`WatchdogSec` loses (counted) records, never the plant (see \"Recording\", Writer). A plant":
        "realtime.md: the cross-reference links recording.md",
    "| 120 | u64 | fault_mask | - | active fault kinds (bit per kind, see the fault docs) |":
        "abi.md: the Feedback table's fault_mask row links the fault mask bits",
}


def norm_doc(line: str) -> str:
    line = re.sub(r"\]\(docs/", "](", line)
    return line.replace("[docs/evidence-notes.md]", "[evidence-notes.md]")


root = Path(__file__).resolve().parent.parent
old = subprocess.run(["git", "-C", str(root), "show", f"{OLD}:README.md"], check=True,
                     capture_output=True, text=True).stdout.split("\n")
new = collections.Counter(l for l in (root / "README.md").read_text().split("\n") if l.strip())
for name in MOVED:
    for l in (root / "docs" / f"{name}.md").read_text().split("\n"):
        if l.strip():
            new[l] += 1
want = collections.Counter(l for l in old if l.strip())
bad = 0
for line, n in want.items():
    have = new[line] + (new[norm_doc(line)] if norm_doc(line) != line else 0)
    if line in REWRITTEN:
        print(f"rewritten: {REWRITTEN[line]}")
        continue
    if have < n:
        bad += 1
        print(f"LOST ({n - have} of {n}): {line}")
    elif have > n and not re.fullmatch(r"[\s`|:-]*|```\w*", line):
        bad += 1
        print(f"DOUBLED ({have} for {n}): {line}")
added = sum(new.values()) - sum(min(new[l], want[l]) for l in new)
print(f"{sum(want.values())} non-empty old lines, {len(REWRITTEN)} rewritten, {bad} lost or doubled; "
      f"about {added} lines added (titles, introductions, links, new sections)")
sys.exit(1 if bad else 0)
