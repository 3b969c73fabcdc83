"""The results written: the JSON document, the formats, JSON Lines streaming, the figure."""
