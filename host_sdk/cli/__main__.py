"""``python -m host_sdk.cli`` runs the ``dorahand`` command line."""

import sys

from host_sdk.cli import main

sys.exit(main())
