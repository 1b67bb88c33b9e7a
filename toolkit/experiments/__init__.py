"""Experiment recipes: what the CLI subcommands run."""
