"""Bad input in the original's own v5 files stays clean: each broken file ends with one error
line naming the file, the spec and the key, exit 2, and no run folder (../shared/specs)."""

import pytest

from test.spec.test_shared_specs import SHARED_SPECS
from test.test_checks import refused

ARC = SHARED_SPECS / "v5" / "benchmark_arc" / "ppo"
pytestmark = pytest.mark.skipif(not ARC.is_dir(), reason=f"{ARC} not present")

CASES = [  # (file, spec, --set values, the text replaced, its replacement, what the error line says)
    ("ppo_mujoco_arc.yaml", "ppo_mujoco_arc", ("env=HalfCheetah-v5", "max_frame=1000"), "Sequential:", "Sequentail:",
     r"key 'agent\.net\.arc': unknown module 'Sequentail' in arc \(did you mean 'Sequential'\?\)"),
    ("ppo_mujoco_arc.yaml", "ppo_mujoco_arc", ("env=HalfCheetah-v5", "max_frame=1000"), "{out_features: 256}", "{out_featurs: 256}",
     r"key 'agent\.net\.arc': malformed arc .*unexpected keyword argument 'out_featurs'"),
    ("ppo_mujoco_arc.yaml", "ppo_mujoco_arc", ("env=HalfCheetah-v5", "max_frame=1000"), "normalize_obs: true",
     'normalize_obs: "yes please"', r"key 'env\.normalize_obs': expected true or false, got 'yes please'"),
    ("ppo_box2d_arc.yaml", "ppo_lunar_continuous_arc", (), "continuous: true", "continuous: true\n    gravity: 3.0",
     r"env 'LunarLander-v3' rejects the spec's keyword arguments .*gravity"),
]


@pytest.mark.parametrize("file, name, sets, old, new, says", CASES, ids=[c[4].split(":")[0] for c in CASES])
def test_a_broken_v5_file_ends_in_one_line(capsys, tmp_path, file, name, sets, old, new, says):
    import re

    text = (ARC / file).read_text()
    assert old in text
    path = tmp_path / file
    path.write_text(text.replace(old, new, 1))
    line = refused(capsys, tmp_path, str(path), name, "dev", *[a for v in sets for a in ("--set", v)])
    assert str(path) in line and re.search(says, line), line
