"""`python -m drake_wbgrasp.sweep`: see drake_wbgrasp.sweep.cli."""

from drake_wbgrasp.sweep.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
