"""Scores of a learned ATG: model error, the forward-model measure, learning curves, rewards
compared."""
