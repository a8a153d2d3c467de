"""foldlab's own subcommands, one module each: ``HELP``, ``configure(parser)`` and ``run(args) -> int``.

Modules here import heavy libraries (torch, lightning) inside ``run``, so that ``foldlab --help`` is quick.
"""
