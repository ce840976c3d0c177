import sys

from pamtwin.cli.main import main

sys.exit(main())
