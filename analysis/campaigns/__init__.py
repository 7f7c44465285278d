"""Monte Carlo campaigns (Chapter 6 style): chunks of dispersed configurations run at the
kinematic level of the coordination dynamics and through the batch engine, on the local cores
or a Dask cluster, stored as they finish and resumable."""

from analysis.campaigns.montecarlo import CampaignResult, ChunkTask, run_campaign, run_chunk
from analysis.campaigns.store import CampaignStore, StoreError

__all__ = [
    "CampaignResult",
    "CampaignStore",
    "ChunkTask",
    "StoreError",
    "run_campaign",
    "run_chunk",
]
