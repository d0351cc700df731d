"""``python -m rhino_hil`` is ``rhino-hil``."""

import sys

from .cli import main

sys.exit(main())
