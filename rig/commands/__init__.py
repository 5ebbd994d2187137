"""The ``rig`` subcommands, one module each."""
