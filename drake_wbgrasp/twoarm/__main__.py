"""`python -m drake_wbgrasp.twoarm`: see drake_wbgrasp.twoarm.cli."""

import sys

from drake_wbgrasp.twoarm.cli import main

sys.exit(main())
