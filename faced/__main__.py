import sys

from faced.cli import main

sys.exit(main())
