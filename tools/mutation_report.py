"""Score per module of the last mutmut run (read from mutants/*.meta).

Usage: python tools/mutation_report.py [MODULE ...]   (dotted names, e.g. service.graph.readonly)
       python tools/mutation_report.py --names [MODULE ...]   the mutants of those modules that
           survived, ended otherwise or have not run yet, one name a line (for ``mutmut run``)

Score = killed / (killed + survived + timeout + suspicious); mutants that no test
reaches ("no tests") count as survivors. Prints the survivors' names for
``mutmut show <name>``.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

KILLED = {1, 3, 37}
SURVIVED = {0, 5, 33}


def module_of(meta: Path) -> str:
    rel = meta.relative_to("mutants").with_suffix("").with_suffix("")
    return ".".join(rel.parts)


def main(argv: list[str]) -> int:
    names_only = bool(argv) and argv[0] == "--names"
    wanted = set(argv[1:] if names_only else argv)
    if names_only:
        for meta in sorted(Path("mutants").rglob("*.py.meta")):
            if wanted and module_of(meta) not in wanted:
                continue
            codes = json.loads(meta.read_text())["exit_code_by_key"]
            for name, c in codes.items():
                if c is None or c not in KILLED | {34}:
                    print(name)
        return 0
    total = Counter()
    print(f"{'module':34} {'killed':>6} {'survived':>8} {'other':>6} {'score':>7}")
    for meta in sorted(Path("mutants").rglob("*.py.meta")):
        mod = module_of(meta)
        if wanted and mod not in wanted:
            continue
        try:
            codes = json.loads(meta.read_text())["exit_code_by_key"]
        except (json.JSONDecodeError, KeyError):  # a run stopped while writing it
            print(f"{mod:34} unreadable {meta}: run the module again")
            continue
        killed = sum(c in KILLED for c in codes.values())
        survived = [k for k, c in codes.items() if c in SURVIVED]
        other = [k for k, c in codes.items() if c is not None and c not in KILLED | SURVIVED and c != 34]
        unchecked = sum(c is None for c in codes.values())
        n = killed + len(survived) + len(other)
        total.update(killed=killed, survived=len(survived), other=len(other), unchecked=unchecked)
        score = f"{100 * killed / n:6.1f}%" if n else "    -"
        note = f"  ({unchecked} not run)" if unchecked else ""
        print(f"{mod:34} {killed:6d} {len(survived):8d} {len(other):6d} {score}{note}")
        for name in survived + other:
            print(f"    {name}  [{'survived' if name in survived else 'exit ' + str(codes[name])}]")
    n = total["killed"] + total["survived"] + total["other"]
    if n:
        print(f"{'all':34} {total['killed']:6d} {total['survived']:8d} {total['other']:6d} {100 * total['killed'] / n:6.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
