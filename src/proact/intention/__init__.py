"""proact.intention."""
