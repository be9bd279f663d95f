import sys

from gear_loop.cli import sim_main

sys.exit(sim_main())
