"""Robot description: the YAML single source of truth and its derivation from mjlab."""
