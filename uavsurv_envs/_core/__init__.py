"""Pure-numpy building blocks shared by the environments (no PettingZoo imports here).

Every function works on arrays with a leading batch axis where the state is batched, so
that the ParallelEnvs (a batch of one) and the vector environments share one code path.
"""
