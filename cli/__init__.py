"""The ``tendtree`` command line: one module per command, the parser in :mod:`.main`."""
