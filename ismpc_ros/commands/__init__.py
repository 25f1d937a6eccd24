"""Subcommands of the `ismpc` console script: one module each, found by `ismpc_ros.cli`.

A module here defines `NAME` (the subcommand), `HELP` (one line), `add_arguments(parser)` and
`run(args) -> int` (the exit code).
"""
