"""Spec files → one typed canonical spec (docs/ARCHITECTURE.md §3)."""

from slm_lab.spec.validate import Spec, fan_out_sets, load_spec, load_spec_dict, spec_to_dict

__all__ = ["Spec", "fan_out_sets", "load_spec", "load_spec_dict", "spec_to_dict"]
