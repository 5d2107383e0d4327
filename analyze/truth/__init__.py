"""Ground truth: the empirical ATG of an object, the offline world built on it, and its report."""
