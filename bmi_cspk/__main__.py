"""``python -m bmi_cspk``: the ``cspk`` command line (:mod:`bmi_cspk.cli`)."""

import sys

from bmi_cspk.cli import console_main

if __name__ == "__main__":
    sys.exit(console_main())
