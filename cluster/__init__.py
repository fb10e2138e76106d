"""The `cmctd-cluster` command line and cluster connection/placement."""
