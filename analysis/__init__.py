"""fleetcert: certify gains, co-simulate fleets and report margins for time-critical
cooperative path following (E. Xargay, *Time-Critical Cooperative Path-Following Control of
Multiple UAVs*)."""

__version__ = "0.1.0"
