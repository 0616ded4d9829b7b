"""Native (C) FMI 2.0 co-simulation FMUs: the shared FMI layer, the models and their builder."""
