"""Co-simulation of generated controllers against the design (see ROADMAP: not implemented yet)."""
