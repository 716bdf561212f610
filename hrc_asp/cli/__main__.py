"""``python -m hrc_asp.cli``: the ``hrc-asp`` command."""

import sys

from hrc_asp.cli import main

sys.exit(main())
