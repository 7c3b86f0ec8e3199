"""The bad-input campaign's pass rate per class of input (issue 28): runs every case
of jaxrt.testing.bad_inputs in-process, each in an empty folder, and prints a
Markdown table (cases, held, pass rate) and the cases that did not hold.

    python experiments/robustness.py            # the table
    python experiments/robustness.py --lines    # and each case's error line
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", action="store_true", help="print each case's error line")
    args = parser.parse_args()
    os.environ.setdefault("JAXRT_CACHE_DIR", "")
    from jaxrt.testing.bad_inputs import CASES, run_case

    start = time.perf_counter()
    outcomes = []
    for case in CASES:
        with tempfile.TemporaryDirectory() as folder:
            outcomes.append(run_case(case, Path(folder)))
    seconds = time.perf_counter() - start
    classes = list(dict.fromkeys(c.cls for c in CASES))
    print("| class of input | cases | held | pass rate |")
    print("|---|---|---|---|")
    for cls in classes:
        mine = [o for o in outcomes if o.case.cls == cls]
        held = sum(o.held for o in mine)
        print(f"| {cls} | {len(mine)} | {held} | {100 * held / len(mine):.0f} % |")
    held = sum(o.held for o in outcomes)
    print(f"| **all** | **{len(outcomes)}** | **{held}** | **{100 * held / len(outcomes):.1f} %** |")
    print(f"\n{len(outcomes)} cases in {seconds:.1f} s")
    for o in outcomes:
        if not o.held:
            print(f"- did not hold: {o.case.cls}: {o.case.name}: {'; '.join(o.problems)}")
        if args.lines:
            print(f"  - {o.case.cls}: {o.case.name}: `{o.stderr.strip().splitlines()[-1] if o.stderr.strip() else ''}`")
    return 0 if held == len(outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
