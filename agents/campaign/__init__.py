"""Campaigns at scale: Monte Carlo landing-site surveys over a whole asteroid, on one machine or a Ray cluster.

A campaign spec (``configs/campaigns/*.yaml``, :mod:`.spec`) is cut into chunks (:mod:`.chunks`: site x
policy x restitution x block of releases, each with a seed derived from what it is), run by an executor
(:mod:`.runner`: Ray by default, a process pool with ``--local``) over :mod:`.worker`'s ``run_chunk`` (one
``agents.evaluation.run_site_episodes`` batch), written chunk by chunk into a Parquet dataset
(:mod:`.storage`), summarised per site (:mod:`.stats`) and turned into maps and tables (:mod:`.report`).
The command line is ``tmgym-campaign`` (:mod:`.cli`).
"""

from .chunks import Chunk, chunk_seed, make_chunks, site_coordinates
from .runner import RunSummary, run_campaign
from .spec import CampaignSpec, SpecError, load_spec
from .storage import read_dataset

__all__ = ["CampaignSpec", "Chunk", "RunSummary", "SpecError", "chunk_seed", "load_spec", "make_chunks",
           "read_dataset", "run_campaign", "site_coordinates"]
