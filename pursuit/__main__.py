"""``python -m pursuit``: see :mod:`pursuit.cli`."""

import os
import sys

try:
    from .cli import main

    status = main()
except KeyboardInterrupt:  # Ctrl-C while the modules load: no traceback either
    print("python -m pursuit: interrupted", file=sys.stderr)
    status = 130
if status == 130:
    # Ctrl-C: what finished is written and the workers are stopped; skip the interpreter's teardown
    # of scipy/cvxpy, which alone can take seconds on a busy machine
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
raise SystemExit(status)
