"""``python -m sins_fmu`` = the ``sins-fmu`` command."""

import sys

from .cli import main

sys.exit(main())
