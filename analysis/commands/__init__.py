"""Sub-commands of `fleetcert`; each module registers one (see `analysis.cli`)."""
