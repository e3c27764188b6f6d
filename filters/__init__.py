"""symsphere's built-in filters: one module per filter, named like the filter id."""
