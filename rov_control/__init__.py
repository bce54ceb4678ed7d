"""Model-based trajectory tracking of underwater vehicles: the laws, references and tools."""
