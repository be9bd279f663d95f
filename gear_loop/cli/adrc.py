"""``python -m gear_loop.cli.adrc VERB ...``: the ``gear-adrc`` command without its console script."""
import sys

from gear_loop.cli import adrc_main

if __name__ == "__main__":
    sys.exit(adrc_main())
