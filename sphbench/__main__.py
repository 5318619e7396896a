"""`python -m sphbench` runs the sphbench program."""
import sys

from .cli import main

sys.exit(main())
