"""Sub-commands of the ``hiergame`` CLI (see ``hiergame_planner.cli.COMMANDS``)."""
