"""proact.task."""
