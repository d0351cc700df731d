"""``python -m rhino_hil`` is ``rhino-hil``."""

import sys

from rhino_hil.cli import main

sys.exit(main())
