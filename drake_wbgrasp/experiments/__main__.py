"""`python -m drake_wbgrasp.experiments`: see drake_wbgrasp.experiments.cli."""

from drake_wbgrasp.experiments.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
