"""The config: the data a rig is made of (its TOML, the servo models, the servo families)."""
