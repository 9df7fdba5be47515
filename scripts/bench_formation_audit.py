"""Time the formation audit (critical points, certified spurious minima, safe k_f) on grids of N robots.

Usage: ``python scripts/bench_formation_audit.py [--sizes 16 64]``. Prints one line per size: wall time, seeds,
critical points by kind, spurious minima and the safe k_f in units of bound (11). The target (docs/theory.md,
"Using the auditor") is a 64-robot grid in under 60 s; timings on a loaded machine are noisy.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter

from rantzer_envs.audit.formation import audit_formation
from rantzer_envs.scenes.formations import formation_preset


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 64])
    args = parser.parse_args(argv)
    for n in args.sizes:
        spec = formation_preset("grid", n)
        t0 = time.perf_counter()
        report = audit_formation(spec)
        wall = time.perf_counter() - t0
        assert report.critical_points is not None and report.safe is not None
        kinds = Counter("formation" if p.at_formation else p.kind for p in report.critical_points)
        print(
            f"grid N={n}: {wall:.1f} s, {report.seeds} seeds, critical points {dict(kinds)}, "
            f"{report.spurious_minima} spurious minima, safe k_f {report.safe.gain / report.paper_bound:.4g} x "
            "bound (11)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
