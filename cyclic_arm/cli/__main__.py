"""``python -m cyclic_arm.cli``."""

import sys

from .app import main

sys.exit(main())
