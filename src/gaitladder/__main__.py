"""``python -m gaitladder``: the command line."""
from gaitladder.cli.main import main

raise SystemExit(main())
