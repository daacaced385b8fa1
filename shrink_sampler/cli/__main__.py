"""``python -m shrink_sampler.cli``: the ``shrink-sampler`` command."""

import sys

from shrink_sampler.cli import main

sys.exit(main())
