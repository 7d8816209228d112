"""Spec files → one typed canonical spec (docs/ARCHITECTURE.md §3): `slm_lab.spec.validate`
(`load_spec`, `load_spec_dict`, `Spec`) is the entry point.

The package imports none of its modules, so that the ground-floor schema types (`base`,
`sections`), which the agent and env packages import, load without the validation pipeline
above them (validate.py imports the agent registries).
"""
