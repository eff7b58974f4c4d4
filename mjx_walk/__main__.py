"""``python -m mjx_walk`` = ``mjx-walk``."""
import sys

from mjx_walk.cli import main

sys.exit(main())
