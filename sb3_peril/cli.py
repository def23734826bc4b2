"""``python -m sb3_peril.cli``: the ``sb3-peril`` console script, :func:`sb3_peril.zoo.cli.main`.

Kept because ``sb3-peril`` scripts installed before the command line moved into :mod:`sb3_peril.zoo` import it.
"""

from sb3_peril.zoo.cli import main

__all__ = ["main"]

if __name__ == "__main__":
    raise SystemExit(main())
