"""Co-simulation master, scenarios, recorders and the `cosim` command line."""
