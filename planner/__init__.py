"""Planning tier: route, MPC (QP build and solver backends), the three-tier stack, closed loop."""

__all__: list[str] = []
