"""Shared by every test directory: the counts of the fuzz and fault-injection tests are
printed at the end of the run (not only with `pytest -s`)."""

import sys


def pytest_terminal_summary(terminalreporter):
    """Print the `COUNT_LINES` that test modules collected (issue 11's counts)."""
    lines = [line for module in list(sys.modules.values())
             for line in getattr(module, 'COUNT_LINES', None) or []
             if isinstance(line, str)]
    if lines:
        terminalreporter.section('fuzz and fault-injection counts')
        for line in lines:
            terminalreporter.write_line(line)
