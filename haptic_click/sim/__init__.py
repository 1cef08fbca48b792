"""The procedural detent-knob tactile simulator (numpy only)."""
