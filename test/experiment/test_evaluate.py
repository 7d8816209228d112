import numpy as np

from slm_lab.experiment.control import Session
from slm_lab.experiment.evaluate import RigorousEval, run_episodes
from slm_lab.experiment.run_data import RunDir
from slm_lab.spec.validate import load_spec_dict
from test.experiment.test_control import spec


class Always:
    """An agent that always takes action `a` (the crash env pays the action as reward)."""

    def __init__(self, a, n):
        self.a, self.n = a, n

    def act(self, state):
        return np.full(self.n, self.a)


def test_run_episodes_collects_exactly_n_returns():
    s = spec(1, seed=0)
    s.env.num_envs = 3
    env = RigorousEval(s.model_copy(update={"meta": s.meta.model_copy(update={"rigorous_eval": 4})}), 0, None).env
    returns, _ = run_episodes(Always(1, 3), env, 4)
    assert returns == [5.0, 5.0, 5.0, 5.0]  # 5 steps of reward 1


def test_rigorous_eval_feeds_the_eval_rows(tmp_path, monkeypatch):
    s = spec(1, seed=0)
    s.meta.rigorous_eval = 2
    session = Session(s, RunDir.create("c", tmp_path), 0, 0, seed=0)
    (rigorous,) = [cb for cb in session.loop.callbacks if isinstance(cb, RigorousEval)]
    real_score = rigorous.score
    monkeypatch.setattr(rigorous, "score", lambda agent: real_score(Always(0, 1)))  # action 0 scores 0
    session.run()
    assert (session.agent.metrics.df("eval")["total_reward"] == 0).all()
    assert rigorous.env.clock.epi == 4 * 2  # 4 eval checkpoints of 2 episodes
    assert session.agent.metrics.df("train")["total_reward"].max() > 0  # training itself scores