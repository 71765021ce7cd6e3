"""The ``compactor`` command line: one module per subcommand."""
