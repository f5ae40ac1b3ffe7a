"""``python -m gaitladder``: the command line."""
from gaitladder.cli.main import main

if __name__ == "__main__":  # spawned worker processes (Dask, multiprocessing) re-import this module
    raise SystemExit(main())
