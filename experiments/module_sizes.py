"""Lines per module of jaxrt/ at two commits, side by side, largest first.

    python experiments/module_sizes.py BEFORE_COMMIT [AFTER_COMMIT]   (default: HEAD)

Prints a Markdown table of every module whose size changed, and the totals.
"""

from __future__ import annotations

import subprocess
import sys


def _sizes(commit: str) -> dict[str, int]:
    names = subprocess.run(["git", "ls-tree", "-r", "--name-only", commit, "jaxrt/"], capture_output=True,
                           text=True, check=True).stdout.split()
    out = {}
    for name in names:
        if name.endswith(".py"):
            text = subprocess.run(["git", "show", f"{commit}:{name}"], capture_output=True, text=True, check=True).stdout
            out[name] = text.count("\n")
    return out


def main(argv: list[str]) -> int:
    before, after = _sizes(argv[0]), _sizes(argv[1] if len(argv) > 1 else "HEAD")
    names = sorted(set(before) | set(after), key=lambda n: -max(before.get(n, 0), after.get(n, 0)))
    print("| module | lines before | lines after |\n|---|---|---|")
    for n in names:
        b, a = before.get(n), after.get(n)
        if b != a:
            print(f"| `{n}` | {'-' if b is None else b} | {'-' if a is None else a} |")
    for label, sizes in (("before", before), ("after", after)):
        v = sorted(sizes.values())
        print(f"\n{label}: {len(v)} modules, {sum(v)} lines, largest {v[-1]}, over 500 lines: {sum(x > 500 for x in v)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
