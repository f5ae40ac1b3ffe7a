"""``python -m gaitladder``: the command line."""
from gaitladder.cli.main import run

if __name__ == "__main__":  # spawned worker processes (Dask, multiprocessing) re-import this module
    run()
