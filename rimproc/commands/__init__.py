"""Command-line subcommands, one module each.

Every module here defines ``add_arguments(parser)`` and ``run(args) -> int``
and imports nothing heavy at module level, so ``rimproc --help`` stays instant.
The registry of commands is :data:`rimproc.cli.COMMANDS`.
"""
