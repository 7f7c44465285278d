"""Monte Carlo campaigns (Chapter 6 style): chunks of dispersed configurations run at the
kinematic level of the coordination dynamics and through the batch engine, on the local cores
or a Dask cluster, stored as they finish and resumable; and gain campaigns (sweeps over a grid
of [gains], each point certified beside its simulated convergence)."""

from analysis.campaigns.montecarlo import CampaignResult, ChunkTask, run_campaign, run_chunk
from analysis.campaigns.store import CampaignStore, StoreError, StoreWarning
from analysis.campaigns.sweep import SweepPoint, run_point, run_sweep

__all__ = [
    "CampaignResult",
    "CampaignStore",
    "ChunkTask",
    "StoreError",
    "StoreWarning",
    "SweepPoint",
    "run_campaign",
    "run_chunk",
    "run_point",
    "run_sweep",
]
