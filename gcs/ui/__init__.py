"""viser adapter: the 3D scene and the operator panel (no flight logic; commands go to the dispatcher)."""
