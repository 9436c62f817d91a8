"""`python -m swarm_bullet ...`: the swarm-bullet command (cli.main)."""

import sys

from .cli import main

sys.exit(main())
