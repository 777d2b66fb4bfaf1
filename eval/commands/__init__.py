"""Subcommands of `vvplan` (see eval/cli.py for the contract)."""
