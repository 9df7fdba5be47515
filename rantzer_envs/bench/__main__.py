"""``python -m rantzer_envs.bench [options]``: the same as ``rantzer bench``."""

import sys

from rantzer_envs.bench.cli import main

sys.exit(main())
