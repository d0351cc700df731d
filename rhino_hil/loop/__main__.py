"""``python -m rhino_hil.loop CMD_FD EVENT_FD SLOT_FD SLOT_BYTES``: the loop process.

See :mod:`rhino_hil.loop.launch`.  Started by :class:`rhino_hil.loop.client.LoopClient`, never by hand.
"""

import sys

from rhino_hil.loop.launch import main

sys.exit(main())
