"""Data files shipped with the constraints package (the default scenario model file)."""
