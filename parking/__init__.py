"""Low-speed parking on a pymunk rigid-body simulator (thesis ch. 4)."""
