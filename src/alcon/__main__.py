import sys

from alcon.cli import main

sys.exit(main())
