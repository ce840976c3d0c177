"""Campaigns: sweep files, their plan, the results table, the Dask runner, the report."""
