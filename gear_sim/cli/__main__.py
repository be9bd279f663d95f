import sys

from gear_sim.cli import main

sys.exit(main())
