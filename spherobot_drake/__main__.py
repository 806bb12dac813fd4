"""``python -m spherobot_drake``: the ``spherobot`` command line (:mod:`spherobot_drake.cli`)."""

import sys

from .cli import main

sys.exit(main())
