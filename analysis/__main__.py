"""`python -m analysis` is the `fleetcert` command."""

import sys

try:
    from analysis.cli import main
except KeyboardInterrupt:  # Ctrl-C while starting
    print("fleetcert: interrupted (Ctrl-C)", file=sys.stderr)
    raise SystemExit(130) from None

raise SystemExit(main())
