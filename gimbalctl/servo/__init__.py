"""One servo at a time: its registers, its identity on the bus, the setup walk."""
