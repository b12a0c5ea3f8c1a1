import sys

from mca_cli.cli import main

sys.exit(main())
