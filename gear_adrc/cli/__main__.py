import sys

from gear_adrc.cli import main

sys.exit(main())
