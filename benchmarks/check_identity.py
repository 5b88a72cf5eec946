"""Episode bit-identity against stored fingerprints (`tests/data/identity/`).

    python benchmarks/check_identity.py               # full episodes, compare with full.json
    python benchmarks/check_identity.py --record      # record full.json from this checkout
    python benchmarks/check_identity.py --short       # the test suite's truncated set (short.json)
    python benchmarks/check_identity.py --short --only demo/   # a subset, by name

Every shipped preset x the systems it applies to x seeds 0 and 1. The default test run
checks the truncated set (`tests/sim/test_identity.py`); this script is the full-length check
a refactoring runs before it claims that nothing changed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from proact.sim.identity import identity_cases, run_case

IDENTITY_DIR = Path(__file__).resolve().parents[1] / "tests" / "data" / "identity"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true", help="write the fingerprints instead")
    ap.add_argument("--short", action="store_true", help="the truncated set of the test suite")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default="", help="only cases whose name contains this")
    ap.add_argument("--dir", type=Path, default=IDENTITY_DIR)
    args = ap.parse_args(argv)
    if args.record and args.only:
        ap.error("--record writes the whole set: it does not take --only")
    name = "short.json" if args.short else "full.json"
    path = args.dir / name
    cases = [c for c in identity_cases() if args.only in c]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        results = dict(
            zip(cases, pool.map(run_case, cases, [args.short] * len(cases)), strict=True)
        )
    took = time.perf_counter() - t0
    if args.record:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        print(f"recorded {len(results)} episodes in {took:.0f} s to {path}")
        return 0
    from proact.sim.fingerprint import fingerprint_diff

    expected = json.loads(path.read_text(encoding="utf-8"))
    bad = 0
    for case, fp in results.items():
        if case not in expected:
            print(f"{case}: no stored fingerprint")
            bad += 1
            continue
        diff = fingerprint_diff(expected[case], fp)
        if diff:
            bad += 1
            print(f"{case}: DIFFERS in {', '.join(diff)}")
    print(f"{len(results) - bad}/{len(results)} episodes bit-identical ({took:.0f} s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
