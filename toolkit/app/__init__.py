"""The application on top of the library: the ``symsphere`` CLI, its commands, the HTML report and batch runs.

It reaches filters only through :mod:`toolkit.registry` by id, never by importing a filter module.
"""
