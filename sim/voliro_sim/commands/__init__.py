"""Subcommands of `voliro-sim` (see voliro_sim.cli)."""
