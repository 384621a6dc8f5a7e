"""The studies' co-simulations (the two-link arm with the generated C)."""
