"""Optimal steering: path-following optimal control problems (direct multiple shooting)."""

__all__: list[str] = []
