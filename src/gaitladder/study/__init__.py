"""Studies: the paper's reproduction and runs over subjects."""
