"""Range models, their constraint families and the generated family tables."""
