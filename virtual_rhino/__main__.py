"""``python -m virtual_rhino`` is ``virtual-rhino``."""

import sys

from .cli import main

sys.exit(main())
