"""kbcrane_cli: the kbcrane command line; other packages add subcommands through the
``kbcrane.command`` entry-point group."""
