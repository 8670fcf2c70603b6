"""``python -m pyraster``: the command line (``pyraster.tools.cli``)."""
from pyraster.tools.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
