"""Pictures (the ``plot`` extra, matplotlib): the lock map, a recorded move."""
