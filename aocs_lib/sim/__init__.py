"""The simulator: a scenario, its shared track, the compiled batched kernel and the
front end that turns a table of parameter sets into a Dataset."""
