"""`python -m visswarm_fly.sitl ...`: the same as `visswarm-fly sitl ...`."""

import sys

from visswarm_fly.cli import main

if __name__ == "__main__":
    sys.exit(main(["sitl", *sys.argv[1:]]))
