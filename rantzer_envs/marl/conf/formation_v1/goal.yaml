# BenchMARL task formation_v1/goal: a new random connected shape of 6 robots per episode, sent in formation
# to a random goal across a field of 20 random obstacles. The keys are formation_v1.parallel_env's arguments.
shape: random
num_robots: 6
task: goal
obstacles: 20
max_cycles: 400
