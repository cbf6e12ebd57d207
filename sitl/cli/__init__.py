"""Subcommands of ``python -m sitl``; one module each, discovered by ``sitl.__main__``."""
