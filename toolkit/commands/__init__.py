"""Extra CLI subcommands, one module each.

A module here defines ``NAME`` (the subcommand), ``add_parser(subparsers)`` (which adds
and returns its :class:`argparse.ArgumentParser`) and ``run(args) -> int``. Errors are
raised as :class:`toolkit.errors.SymsphereError` subclasses; :func:`toolkit.cli.main`
prints them as one line.
"""
