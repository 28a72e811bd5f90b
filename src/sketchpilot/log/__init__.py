"""Flight logs (MCAP) and reports."""
