"""Plant stepping: any FMU (FMI 2.0/3.0, model exchange or co-simulation) behind one
macro-step interface whose ports the caller names."""
