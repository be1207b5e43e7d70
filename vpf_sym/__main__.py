import sys

from vpf_sym.cli import main

sys.exit(main())
