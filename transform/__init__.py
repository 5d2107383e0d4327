"""transform: perception -- tag features, filtered positions, tactile features and aspects."""
