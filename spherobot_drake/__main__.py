"""``python -m spherobot_drake``: the ``spherobot`` command line (:mod:`spherobot_drake.cli`)."""

from .cli import program

program()
