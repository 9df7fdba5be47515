# BenchMARL task formation_v1/square: the paper's square (N = 4) reaches its shape anywhere among 8 random
# obstacles. The keys are formation_v1.parallel_env's arguments; max_cycles is also the evaluation horizon.
formation: square
obstacles: 8
max_cycles: 200
