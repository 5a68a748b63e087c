"""``python -m sloshy``: the ``sloshy`` command line (the same program as ``sloshy``)."""

from __future__ import annotations

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
