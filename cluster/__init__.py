"""The top layer (`cmctd.cluster`): the `cmctd-cluster` command line, planners by name on a chosen back end, the
Ray connection and where the actors go. It alone turns user input into work and decides where that work runs.

- `cli` — `cmctd-cluster`: builds the sub-commands and dispatches; a `UserError` is one `error:` line, exit 2.
- `commands` — one module per sub-command.
- `composers` — planners by name for every family: the registry's, and the graph composers on a back end.
- `connection` — connecting to Ray: an embedded single-node Ray, or a running cluster by address (probed first).
- `placement` — where the actors go, decided from the cluster's resources (GPUs, dedicated nodes, restarts).
- `ray_log` — Ray's own messages into a log file, out of the user's terminal.
"""
