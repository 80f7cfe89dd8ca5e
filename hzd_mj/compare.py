"""``python -m hzd_mj.compare``: the command hzd_mj.product.report.compare implements (its docstring is the
usage). This module stays here so that the command and its console script keep their names."""

import sys

from .product import cli

cli.prepare_process()  # closed or ASCII streams, an unwritable HOME: before the command's imports

from .product.report.compare import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
