"""`python -m learn ...` (as `torchrun -m learn train ...` runs it): the `learn` command."""

import sys

from learn.cli import main

sys.exit(main())
