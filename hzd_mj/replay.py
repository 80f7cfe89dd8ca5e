"""``python -m hzd_mj.replay``: the command hzd_mj.product.report.replay implements (its docstring is the
usage). This module stays here so that the command and its console script keep their names."""

import sys

from .product import cli

cli.prepare_process()  # closed or ASCII streams, an unwritable HOME: before the command's imports

from .product.report.replay import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
