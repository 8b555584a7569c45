"""`python -m adp_tracker.analysis.report BAG ...`: the analyze command."""

import sys

from adp_tracker.analysis.report import main

if __name__ == '__main__':
    sys.exit(main())
