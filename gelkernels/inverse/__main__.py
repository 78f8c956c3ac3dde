"""python -m gelkernels.inverse {inverse,lcurve} ... (gelkernels/inverse/cli.py)."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
