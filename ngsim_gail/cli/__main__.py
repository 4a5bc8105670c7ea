"""``python -m ngsim_gail.cli``: the ``ngsim-gail`` command."""

import sys

from ngsim_gail.cli import main

sys.exit(main())
