"""``python -m nsguard_ref`` runs the command line."""

import sys

from nsguard_ref.cli import main

sys.exit(main())
