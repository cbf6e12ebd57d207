"""Subcommands of ``python -m policies``; one module each (``add_parser(subparsers)``), discovered
by ``policies.__main__``."""
