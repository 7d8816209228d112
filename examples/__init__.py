"""Example custom environments for SLM Lab (book Part IV: designing environments).

Run from the repo root, e.g. `slm-lab run examples/grid_target_spec.json grid_target_ppo train`.
"""
