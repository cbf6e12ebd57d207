"""Subcommands of ``python -m policies``; one module each (``add_parser(subparsers)``), discovered
by ``policies.__main__``."""


import argparse as _argparse


class HelpFormatter(_argparse.RawDescriptionHelpFormatter, _argparse.ArgumentDefaultsHelpFormatter):
    """--help keeps the description's own line breaks and shows each option's default (unless it
    is None, a flag's False, or the help says its default itself)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default is None or action.default is False or "default" in text:
            return text
        return super()._get_help_string(action)
