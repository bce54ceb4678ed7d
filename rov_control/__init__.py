"""Model-based trajectory tracking of underwater vehicles: six laws, references and tools."""
