"""`python -m drake_wbgrasp.bench`: see drake_wbgrasp.bench."""

from drake_wbgrasp.bench.command import main

if __name__ == "__main__":
    raise SystemExit(main())
