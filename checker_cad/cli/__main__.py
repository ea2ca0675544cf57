import sys

from checker_cad.cli import main

sys.exit(main())
