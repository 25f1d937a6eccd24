"""Subcommands of the `ismpc` console script: one module each, found by `ismpc_ros.cli`.

A module here defines `NAME` (the subcommand), `HELP` (one line), `add_arguments(parser)` and
`run(args) -> int` (the exit code).
"""

import argparse
import math
import os
from pathlib import Path


def _number(text: str, kind: type, minimum: float, strict: bool, unit: str,
            maximum: float | None = None):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text[:40]!r} is not a {kind.__name__}') from None
    if kind is int:
        bound = f'an integer in [{minimum:g}, {maximum:g}]' if maximum is not None else \
            f'an integer >= {minimum:g}'
    else:
        bound = f'finite and {"> " if strict else ">= "}{minimum:g}' + (
            f' and <= {maximum:g}' if maximum is not None else '')
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an integer beyond the float range
        finite = False
    if not finite or value < minimum or (strict and value == minimum) or \
            (maximum is not None and value > maximum):
        raise argparse.ArgumentTypeError(f'must be {bound}{unit}, got {text[:40]}')
    return value


def positive_float(unit: str = '', maximum: float | None = None):
    """An argparse `type`: a finite float > 0 (and <= `maximum`; `unit` such as ' [s]' goes
    in the error)."""
    def parse(text: str) -> float:
        return _number(text, float, 0.0, True, unit, maximum)
    parse.__name__ = 'positive number'
    return parse


def integer(minimum: int, maximum: int, unit: str = ''):
    """An argparse `type`: an integer in [minimum, maximum]."""
    def parse(text: str) -> int:
        return _number(text, int, minimum, False, unit, maximum)
    parse.__name__ = 'integer'
    return parse


# [s] the longest simulated time a command takes (a scenario's, ismpc_core.scenario)
MAX_DURATION = 1e6


def seed(text: str) -> int:
    """An argparse `type`: a seed, an integer in [0, 2**32) (numpy's and PyBullet's range)."""
    value = _number(text, int, 0, False, '')
    if value >= 2**32:
        raise argparse.ArgumentTypeError(f'must be < 2**32, got {text}')
    return value


def output_directory(text: str) -> Path:
    """An argparse `type`: a directory to write, neither '' (argparse would make it '.', the
    current directory) nor the root directory."""
    if not text.strip():
        raise argparse.ArgumentTypeError("'' names no directory (use . for the current one)")
    path = Path(text)
    if path.resolve() == Path(os.path.abspath(os.sep)):
        raise argparse.ArgumentTypeError(f'{text} is the root directory: choose a directory '
                                         'of its own')
    return path
