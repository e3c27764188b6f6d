"""symsphere toolkit: mesh model, I/O, validation, parameters, registry, graph engine, CLI."""

__version__ = "0.1.0"
