import sys

from pidrobust.cli.main import main

sys.exit(main())
