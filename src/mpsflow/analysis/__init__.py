"""Analysis of runs: analytic reference solutions, surge front, still water, channel profiles."""
