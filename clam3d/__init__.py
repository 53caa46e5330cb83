"""3D surface-energy minimiser for drops on fibers (clamshells, gravity, stability)."""
