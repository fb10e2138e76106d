"""One module per sub-command: `add_parser(subparsers)` and the `run(args)` it registers."""
