"""The paper's evaluation: Table I and the figures."""
