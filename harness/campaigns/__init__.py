"""Campaigns: campaign files, the results store and sweep, the onset bisection, regression."""
