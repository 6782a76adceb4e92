"""Serial bridge to real e-puck robots (advanced sercom), same topics as the simulator."""
