import sys

from partialmatch.cli import main

sys.exit(main())
