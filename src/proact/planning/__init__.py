"""proact.planning."""
