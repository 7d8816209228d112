"""Spec files → one typed canonical spec (DESIGN.md §2)."""

from slm_lab.spec.template import expand_spec_params
from slm_lab.spec.validate import Spec, load_spec, load_spec_dict, spec_to_dict

__all__ = ["Spec", "expand_spec_params", "load_spec", "load_spec_dict", "spec_to_dict"]
