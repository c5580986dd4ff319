#!/usr/bin/env python3
"""Run every ```python block of a markdown file, each in a fresh interpreter.

Usage: run_doc_snippets.py FILE.md [FILE.md ...]   (from the repository root)

Each block runs as written, from the current folder; a block that raises
(its asserts included) fails the run, with the block's heading and line.
So the docs' queries cannot drift from the data or the schemas.
"""

import re
import subprocess
import sys
import time


def blocks(path):
    """(line, heading, code) of every ```python block."""
    heading = ""
    out = []
    lines = open(path, encoding="utf-8").read().split("\n")
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            heading = line.lstrip("#").strip()
        if re.match(r"^```python\s*$", line):
            start = i + 1
            j = start
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            out.append((start + 1, heading, "\n".join(lines[start:j]) + "\n"))
            i = j
        i += 1
    return out


def main(paths):
    failed = 0
    total = 0
    for path in paths:
        for line, heading, code in blocks(path):
            total += 1
            t = time.time()
            r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
            ms = (time.time() - t) * 1000
            if r.returncode == 0:
                print(f"ok   {path}:{line} ({heading}) {ms:.0f} ms")
            else:
                failed += 1
                print(f"FAIL {path}:{line} ({heading})\n{r.stdout}{r.stderr}", file=sys.stderr)
    if total == 0:
        print("no python blocks found", file=sys.stderr)
        sys.exit(1)
    print(f"{total - failed} of {total} snippets ran")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main(sys.argv[1:])
