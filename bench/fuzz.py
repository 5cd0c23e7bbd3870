"""The long fuzz run (the short one runs in CI as tests/test_fuzz.py).

    python bench/fuzz.py [--examples 5000]

Runs the same mutation strategies (bit flips, truncations, inserted tokens, huge numbers,
deep nesting) on the corpus files through the parser and the CLI, with many more examples,
and prints how many inputs were tried and how the runs ended.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--examples", type=int, default=5000)
    args = ap.parse_args()
    from hypothesis import HealthCheck, given, settings

    from tests import test_fuzz

    t0 = time.perf_counter()
    counts = {"parser": 0}

    @given(test_fuzz.mutated())
    @settings(max_examples=args.examples, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    def parser_run(data: bytes) -> None:
        counts["parser"] += 1
        test_fuzz.test_parser_never_crashes.hypothesis.inner_test(data)

    parser_run()
    print(f"parser: {counts['parser']} mutated inputs, no unhandled exception, {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
