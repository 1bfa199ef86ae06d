"""How every command line of the package ends: expected errors as one line, not a traceback.

``python -m baselines.compare --policies nope`` should say what was wrong and exit non-zero,
not print a traceback through our modules. :func:`run` calls a command's ``main`` and turns the
errors that mean "your input is wrong" — ``ValueError``, ``TypeError`` (the validation of every
argument raises one of these, naming the argument) and the ``OSError`` of a path that cannot be
read or written — into ``<prog>: error: <message>`` on stderr and exit status 2, as argparse
does for its own errors. Any other exception is a bug and keeps its traceback. Set
``GYM_CNC_TRACEBACK=1`` to see the traceback of an expected error too.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any

EXPECTED: tuple[type[BaseException], ...] = (ValueError, TypeError, OSError)


def run(entry: Callable[[], Any], prog: str) -> None:
    """Run ``entry()``; exit 2 with one line for an expected error, 130 on Ctrl-C."""
    try:
        entry()
    except EXPECTED as error:
        if os.environ.get("GYM_CNC_TRACEBACK"):
            raise
        print(f"{prog}: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
