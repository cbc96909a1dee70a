"""``python -m service.cli``: the ``cdpr`` command."""

import sys

from service.cli import main

sys.exit(main())
