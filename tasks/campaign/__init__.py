"""Campaigns: laws x generated worlds x disturbance levels x seeds, resumable, on a pool or Ray (docs/campaigns.md).

`python -m tasks.campaign` runs `tasks.campaign.run.main`."""

from tasks.campaign.run import DEFAULT_CAMPAIGN, main, run_campaign

__all__ = ["DEFAULT_CAMPAIGN", "main", "run_campaign"]
