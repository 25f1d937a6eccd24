"""Subcommands of the `ismpc` console script: one module each, found by `ismpc_ros.cli`.

A module here defines `NAME` (the subcommand), `HELP` (one line), `add_arguments(parser)` and
`run(args) -> int` (the exit code).
"""

import argparse
import math
import os
from pathlib import Path


def _number(text: str, kind: type, minimum: float, strict: bool, unit: str):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a {kind.__name__}') from None
    if not math.isfinite(value) or value < minimum or (strict and value == minimum):
        bound = f'> {minimum:g}' if strict else f'>= {minimum:g}'
        raise argparse.ArgumentTypeError(f'must be finite and {bound}{unit}, got {text}')
    return value


def positive_float(unit: str = ''):
    """An argparse `type`: a finite float > 0 (`unit` such as ' [s]' goes in the error)."""
    def parse(text: str) -> float:
        return _number(text, float, 0.0, True, unit)
    parse.__name__ = 'positive number'
    return parse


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
