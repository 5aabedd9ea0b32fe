"""The fast multi-agent simulator (`visswarm-fly sim`): missions in simulated time.

- `physics`: the agents as vehicles of the one vehicle model (`visswarm_fly.dynamics`), headings;
- `neighbours`: who could be in whose picture (all pairs, or a k-d tree with a range);
- `agents`: each agent's lifecycle (the onboard agent's) and motion mode;
- `runner`: `Simulation(mission, out_dir).run()`, the control loop over SwarmControllers;
- `groups`: the controller groups; `mode_masks`: what the motion modes say, and the
  neighbour index; `profiles`: the climb, landing, goto and brake velocities; `recording`:
  the run directory;
- `agent_count`: `--agents N` re-gridding; `progress`: the terminal bar; `command`: the CLI.
"""
