"""``python -m isph_petsc ...`` is the same as the ``isph-petsc`` console script."""
import sys

from .cli import main

sys.exit(main())
