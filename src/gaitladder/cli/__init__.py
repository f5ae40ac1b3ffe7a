"""The ``gaitladder`` command line: argument handling only; every command calls the library."""
from gaitladder.cli.main import main

__all__ = ["main"]
