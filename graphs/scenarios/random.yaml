# A world drawn from a seed (random_scenario); change the seed for another one.
# `alight sim random:SEED` does the same without a file.
random: {seed: 42}
