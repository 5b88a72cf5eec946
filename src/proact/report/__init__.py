"""proact.report."""
