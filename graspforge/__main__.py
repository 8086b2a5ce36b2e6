"""``python -m graspforge`` = the ``graspforge`` command."""

from graspforge.cli import main

main()
