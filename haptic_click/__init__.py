"""haptic_click."""
