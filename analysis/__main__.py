"""`python -m analysis` is the `fleetcert` command."""

from analysis.cli import main

raise SystemExit(main())
