"""Subcommands of the ``rd2`` command line (see :mod:`sb3_rd2.cli`)."""
