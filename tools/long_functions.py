#!/usr/bin/env python3
"""Lists the Rust functions longer than a number of lines, longest first.

    python3 tools/long_functions.py 100 src tests benches

A function's length runs from its `fn` line to its closing brace (doc comments and
attributes not counted). Braces are counted after removing string and character literals
and line comments, which is enough for this code base (a brace inside a raw string or a
block comment would throw a count off). Nested functions are listed on their own too.
"""
import os
import pathlib
import re
import sys

FN = re.compile(
    r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+"[^"]*"\s+)?fn\s+(\w+)'
)


def code_of(line):
    """The line without string and character literals and without its `//` comment."""
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])'", "''", line)
    return line.split("//")[0]


def length(lines, i):
    """Lines of the function starting at line `i` (None for a declaration without a body)."""
    depth, started = 0, False
    for j in range(i, len(lines)):
        code = code_of(lines[j])
        if not started and ";" in code and "{" not in code:
            return None
        for ch in code:
            if ch == "{":
                depth, started = depth + 1, True
            elif ch == "}":
                depth -= 1
        if started and depth == 0:
            return j - i + 1
    return None


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    limit, rows = int(sys.argv[1]), []
    for root in sys.argv[2:]:
        root = pathlib.Path(root)
        files = [root] if root.is_file() else sorted(root.rglob("*.rs"))
        for path in files:
            lines = path.read_text().splitlines()
            for i, line in enumerate(lines):
                m = FN.match(line)
                n = length(lines, i) if m else None
                if n is not None and n > limit:
                    rows.append((n, f"{path}:{i + 1}", m.group(7)))
    for n, where, name in sorted(rows, reverse=True):
        print(f"{n:5} {where} {name}")


if __name__ == "__main__":
    try:
        main()
        sys.stdout.flush()
    except BrokenPipeError:
        # the reader (`| head`) stopped early: that is its choice, not an error. Point stdout
        # at /dev/null so Python's flush at exit does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
