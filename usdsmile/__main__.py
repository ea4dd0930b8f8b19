import sys

from usdsmile.cli import main

sys.exit(main())
