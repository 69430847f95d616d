"""Ground truth and grid geometry."""
