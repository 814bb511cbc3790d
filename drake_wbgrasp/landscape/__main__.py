"""`python -m drake_wbgrasp.landscape`: see `drake_wbgrasp.landscape.cli`."""

import sys

from drake_wbgrasp.landscape.cli import main

if __name__ == "__main__":
    sys.exit(main())
