"""Flying the fleet: the batch numpy engine and the FMU co-simulation master, one set of laws."""
