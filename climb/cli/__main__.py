"""`python -m climb.cli`: the same as the `climb` console script."""
import sys

from . import main

sys.exit(main())
