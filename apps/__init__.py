"""Industrial applications: YAML task graphs (and the little Python they need)."""

__all__: list[str] = []
