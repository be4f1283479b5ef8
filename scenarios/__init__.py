"""Scenario tier: roads, hazards, pedestrians, traffic, visibility, simulated drivers, the study."""

__all__: list[str] = []
