"""``python -m pyraster.study [--quick] [--out DIR] [--only NAME ...]``: see ``pyraster.study``."""
from __future__ import annotations

import argparse
import sys
from typing import Optional

from pyraster.study import STUDIES, run


def main(argv: Optional[list[str]] = None) -> int:
    """Parse the arguments, run the studies; exit status 1 if any study failed."""
    ap = argparse.ArgumentParser(prog="python -m pyraster.study",
                                 description="Speed against accuracy: charts and tables.")
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test, about a minute)")
    ap.add_argument("--out", default="docs/study", help="output folder (default docs/study)")
    ap.add_argument("--only", nargs="+", choices=STUDIES, help="run only these studies")
    args = ap.parse_args(argv)
    results = run(args.out, quick=args.quick, only=args.only)
    failed = [n for n, r in results.items() if any(x.startswith("failed") for x in r.notes)]
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
