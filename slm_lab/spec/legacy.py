"""Keys of the original lab's spec files that its code never read: warned about once, then dropped.

The original set each component's attributes from a fixed list of keys, and its search only
touched the spec at search time, so a stale key ran silently. Here an unknown key is an error
(a typo should not run as a default), except the keys below: the original's own library has
them, and they meant nothing there either. Each is dropped only where the typed spec does not
know it (SIL reads `sil_policy_loss_coef`; under PPO it is legacy).
"""

from __future__ import annotations

from typing import Any

from slm_lab.lib import logger

log = logger.get_logger(__name__)

# dotted key path (a spec key, or the path a search key sets) → why the original never read it
LEGACY_KEYS = {
    # the book's lunar_pg "ppo_sil" specs name PPO, whose key list has none of SIL's keys
    "agent.algorithm.sil_policy_loss_coef": "PPO does not read SIL's keys",
    "agent.algorithm.sil_val_loss_coef": "PPO does not read SIL's keys",
    "agent.algorithm.training_batch_iter": "only the DQN family and SIL read it",
    # the env reads normalize_state; the book's dqn_lunar_search specs also set it here
    "agent.algorithm.normalize_state": "the env section's key, never read by an algorithm",
    # searched, but the algorithms read clip_eps_spec / entropy_coef_spec
    "agent.algorithm.clip_eps": "PPO reads clip_eps_spec",
    "agent.algorithm.entropy_coef": "the algorithms read entropy_coef_spec",
    # net keys of lab versions before the book, searched by its lunar and mountain_car specs
    "agent.net.lr_decay_frequency": "no net of the book or v5 reads it; lr_scheduler_spec does this",
    "agent.net.lr_anneal_timestep": "no net of the book or v5 reads it; lr_scheduler_spec does this",
    "agent.net.clip_grad": "no net of the book or v5 reads it; clip_grad_val does this",
    # RecurrentNet keys nested one level too deep in the book's lunar_pg search
    "agent.net.lr_scheduler_spec.seq_len": "not an lr scheduler argument; net.seq_len is the RecurrentNet's",
    "agent.net.lr_scheduler_spec.rnn_hidden_size":
        "not an lr scheduler argument; net.rnn_hidden_size is the RecurrentNet's",
    # the book's ddqn_lunar_search nests its searched key in an "agent" inside the agent
    "agent.agent.training_batch_iter": "the key sits one 'agent' too deep; agent.algorithm's is the read one",
    # the book's Ray search read it as GPUs per session (train runs never did); v5 never reads it
    "meta.num_gpus": "search trial resources are meta.search_resources here",
}

# book search keys with one underscore before the space type: not search keys to the original
# (its search split keys on '__'), and ignored by the train runs these specs were made for
LEGACY_SEARCH_KEYS = {
    "agent.algorithm.training_batch_iter_choice": "one underscore is no search type; '__choice' is",
    "agent.memory.max_size_choice": "one underscore is no search type; '__choice' is",
}

_warned: set[tuple[str | None, str | None, str]] = set()


def warn_ignored(file: str | None, spec_name: str | None, key_path: str, why: str) -> None:
    """Log once per process and key that a legacy key is ignored."""
    if (file, spec_name, key_path) in _warned:
        return
    _warned.add((file, spec_name, key_path))
    where = ": ".join(p for p in (file, f"spec '{spec_name}'" if spec_name else None) if p)
    log.warning(f"{where + ': ' if where else ''}key '{key_path}' ignored, as the original lab did ({why})")


def drop_key(d: dict, key_path: str) -> None:
    """Remove the dotted `key_path` from the nested dict `d` (it is known to be there)."""
    *parents, last = key_path.split(".")
    for part in parents:
        d = d[part]
    del d[last]


def drop_legacy_search(search: Any, file: str | None, spec_name: str | None, prefix: str = "") -> Any:
    """A copy of a raw (book nested or v5 dotted) search section without LEGACY_SEARCH_KEYS."""
    if isinstance(search, list):  # the book's list of one agent / env
        return [drop_legacy_search(item, file, spec_name, prefix) for item in search]
    if not isinstance(search, dict):
        return search
    kept = {}
    for key, value in search.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if path in LEGACY_SEARCH_KEYS:
            warn_ignored(file, spec_name, f"search.{path}", LEGACY_SEARCH_KEYS[path])
        elif "__" in str(key):
            kept[key] = value
        else:
            kept[key] = drop_legacy_search(value, file, spec_name, path)
    return kept
