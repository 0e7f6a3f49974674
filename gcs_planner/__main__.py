"""``python -m gcs_planner``: the ``gcs-plan`` command, for an interpreter whose scripts are not on PATH."""

from gcs_planner.cli import main

main()
