"""``python -m hzd_mj.sweep``: the command hzd_mj.product.sweep_cli implements (its docstring is the
usage). This module stays here so that the command and its console script keep their names."""

import sys

from .product.sweep_cli import main

if __name__ == "__main__":
    sys.exit(main())
