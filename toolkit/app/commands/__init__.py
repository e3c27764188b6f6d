"""The CLI subcommands, one module each.

A module here defines ``NAME`` (the subcommand), ``HELP`` (one line for ``symsphere --help``),
``configure(parser)`` (adds its arguments; options that set a filter parameter are generated
from the filter's declaration by :mod:`toolkit.app.options`) and ``run(args) -> int``. Errors
are raised as :class:`toolkit.errors.SymsphereError` subclasses; :func:`toolkit.app.cli.main`
prints them as one line.
"""
