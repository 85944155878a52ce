import sys

from iblkit.cli import main

sys.exit(main())
