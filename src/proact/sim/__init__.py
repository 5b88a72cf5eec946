"""proact.sim."""
