"""`python -m sphbench` runs the sphbench program."""
import sys

from .entry import main

sys.exit(main())
