"""Closed-loop libration damping demo: simulator + controller processes vs open loop.

    .venv/bin/python examples/closed_loop_demo.py --orbits 2 --out results/closed_loop

See ``edt_ros/demo.py`` (``--help``) for what it runs and writes.
"""

import sys

from edt_ros.demo import main

if __name__ == "__main__":
    sys.exit(main())
