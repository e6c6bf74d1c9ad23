"""``python -m biped``: the command-line interface (see :mod:`biped.cli`)."""

from .cli import main

__all__ = ["main"]

if __name__ == "__main__":
    raise SystemExit(main())
