"""The commands the reference agents add to ``timegen`` (``train``, ``reproduce``).

Registered in the ``timegen.commands`` entry-point group (``pyproject.toml``); each module
has ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``, like the core's commands.
"""
