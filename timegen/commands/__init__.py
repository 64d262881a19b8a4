"""Subcommands of the ``timegen`` CLI: each module has ``add_arguments`` and ``run``."""
