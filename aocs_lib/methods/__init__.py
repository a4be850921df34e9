"""Methods that know neither a spacecraft nor a paper: sampling and sample sizes,
the particle swarm, the ensemble runner and the statistics of an ensemble."""
