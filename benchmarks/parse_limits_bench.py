"""Time the refusal of oversized number literals by the one number reader (cad.rationals.read_number).

Unbounded, several of these literals take minutes or all memory; with the parse limits they are
refused before any big-number arithmetic. The tests check that (tests/cad/test_rationals.py, by the
memory the refusal allocates); this script measures how long the refusals take on this machine.

    python benchmarks/parse_limits_bench.py [--repeat N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cad.errors import NumberError, ParseLimitError  # noqa: E402
from cad.formula import ParseLimits  # noqa: E402
from cad.rationals import read_number  # noqa: E402

CASES = ["1e999999999", "-1e-1000000", "1e" + "9" * 5000, "9" * 5000, "7" * 3500, "1/" + "3" * 3900,
         "(((9^99)^99)^99)", "1" * 10_000_000]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    limits = ParseLimits()
    for text in CASES:
        best = float("inf")
        for _ in range(args.repeat):
            t = time.perf_counter()
            try:
                read_number(text, limits, max_length=10_000)
                outcome = "read"
            except (ParseLimitError, NumberError) as e:
                outcome = getattr(e, "limit", None) or getattr(e, "kind", "refused")
            best = min(best, time.perf_counter() - t)
        label = text if len(text) <= 24 else f"{text[:12]}... ({len(text)} characters)"
        print(f"{label:<40} {outcome:<22} best of {args.repeat}: {best * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
