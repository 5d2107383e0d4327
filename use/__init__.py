"""Using the learned ATGs as forward models: object identification and swap monitoring."""
