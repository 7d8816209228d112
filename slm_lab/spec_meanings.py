"""What each spec key means, for docs/SPEC.md (slm_lab/spec_doc.py). Types, defaults and the
classes that take a key come from the models; a key missing here fails test/test_spec_doc.py."""

INTRO = """# Spec keys

Every key of every section of a spec, generated from the lab's spec models by
`python -m slm_lab.spec_doc` (test/test_spec_doc.py fails when this page is stale). Section
names are those of the canonical spec (`slm-lab show SPEC_FILE SPEC_NAME` prints one with every
default filled in); the book's generation writes `agent` and `env` as lists of one and adds
`body`, which the lab reads the same way. A key not listed is an error, with a did-you-mean.

Types: `int`, `float` (YAML's `3e-4` and JSON strings such as `"3e-4"` count as numbers),
`bool`, `string`, `null`; quoted values are the only ones allowed. `schedule` is a mapping of
the keys under "Schedules". Optimiser, loss and lr scheduler specs are `{"name": CLASS, ...}`
with the keyword arguments of that torch class (`torch.optim`, `torch.nn` losses,
`torch.optim.lr_scheduler`, plus the lab's `LinearToZero` with `frame`, and `GlobalAdam` /
`GlobalRMSprop` / `Lookahead`); each argument is checked against the type the class declares.
"""

_SECTIONS = {
    "spec": "The sections of a spec. In a file, specs are keyed by their name.",
    "agent": "One agent: its algorithm, memory and net(s), each a section whose keys depend on the class it names.",
    "algorithm": "Keys of `agent.algorithm`, by the algorithm `name` takes; \"algorithms\" lists those that take the key.",
    "memory": "Keys of `agent.memory`, by the memory class `name` takes.",
    "net": ("Keys of `agent.net` by net `type`; \"read by algorithms\" lists the algorithms whose code reads the "
            "key (\"all\": every algorithm with a net)."),
    "schedule": "A value that decays over training steps (frames unless the algorithm says otherwise).",
    "env": "The environment: a gymnasium id or a custom env, vectorised `num_envs` times.",
    "meta": "How the run is organised: sessions, trials, checkpoints, search.",
    "search": ("A mapping of dotted spec key paths with a search type suffix, e.g. "
               "`\"agent.algorithm.gamma__grid_search\": [0.9, 0.99]` (the book nests them like the spec: "
               "`{{\"agent\": [{{\"algorithm\": {{\"gamma__grid_search\": [...]}}}}]}}`). Types: {types}; "
               "`grid_search` and `choice` take a list of values, the others the numbers Ray Tune's function "
               "of that name takes. `slm-lab run SPEC_FILE SPEC_NAME search` runs `meta.max_trial` trials."),
}

MEANINGS = {
    "_sections": _SECTIONS,
    "spec": {
        "name": "the spec's name (the key it has in its file); run folders and files start with it",
        "agent": "the agent (below)",
        "env": "the environment (below)",
        "meta": "sessions, trials, checkpoint frequencies (below)",
        "search": "hyperparameter search space (below); only `search` mode reads it",
        "spec_file": "written by the lab: the file the spec was read from",
    },
    "agent": {
        "name": "a label for the agent, shown in logs",
        "algorithm": "the algorithm: `name` is its class, e.g. `PPO`",
        "memory": "the experience memory: `name` is its class, e.g. `Replay`",
        "net": "the (actor) net: `type` is its class, e.g. `MLPNet`; `{}` for `Random`",
        "critic_net": "a separate critic net spec where an algorithm takes one (SAC's Q-nets); default: `net`'s",
    },
    "algorithm": {
        "alpha_lr": "SAC/CrossQ: learning rate of the entropy temperature alpha (null: the actor's)",
        "spectral_norm": "SAC/CrossQ: spectral norm on each critic's penultimate Linear layer",
        "compile": ("build the loss (and so its backward) as one `torch.compile` graph: SAC/CrossQ's critics, "
                    "A2C's batch loss, PPO's minibatch loss, the DQN family's Q loss; fewer, fused kernels where launching them "
                    "is the cost; the compile is paid at the first update (README, Benchmarks: what it gains "
                    "on a 2-core CPU); needs a C++ compiler; rounding differs from eager"),
        "name": "the algorithm class",
        "action_pdtype": ("action distribution: `Categorical`, `Argmax`, `GumbelSoftmax` (Discrete); `Normal`, "
                          "`Beta`, `MultivariateNormal`, `Gumbel` (Box); `default` picks Categorical or Normal"),
        "action_policy": ("how actions are chosen: `default` samples the distribution, `epsilon_greedy` and "
                          "`boltzmann` explore by `explore_var_spec` (Discrete only), `random` acts at random"),
        "explore_var_spec": "ε (epsilon_greedy) or τ (boltzmann) over training",
        "gamma": "discount factor γ of future rewards",
        "training_frequency": ("how often training is due: episodes (OnPolicyReplay), vector steps "
                               "(OnPolicyBatchReplay), transitions (Replay); ActorCritic's rollout length "
                               "when `num_step_returns` is unset"),
        "center_return": "subtract the batch mean of the returns (REINFORCE's simple baseline, book §2.5.1)",
        "entropy_coef_spec": "entropy bonus coefficient β over training; unset: 0",
        "lam": "GAE λ (Schulman et al. 2016); unset: n-step returns",
        "num_step_returns": "n of n-step returns when `lam` is unset (also the rollout length)",
        "policy_loss_coef": "weight of the policy loss",
        "val_loss_coef": "weight of the value loss",
        "normalize_advantages": "standardise advantages per batch (`\"standardize\"` is the book's spelling of true)",
        "normalize_v_targets": "scale value targets by a running standard deviation",
        "symlog": "the critic learns symlog(V) (DreamerV3), for large returns",
        "clip_eps_spec": "PPO's clipping ε over training",
        "time_horizon": "vector steps per PPO rollout (× num_envs samples)",
        "minibatch_size": "samples per PPO minibatch",
        "training_epoch": "passes over each rollout",
        "clip_vloss": "clip the value loss around the rollout's predictions (CleanRL's clip_vloss)",
        "clip_val_loss": "the book's name for `clip_vloss`",
        "training_start_step": ("transitions collected before training starts (SAC acts at random until then); "
                                "unset: the memory's batch_size"),
        "training_iter": "batches sampled per training (SAC: gradient steps per training; unset: num_envs)",
        "policy_delay": "SAC: the actor and α step once every `policy_delay` critic steps",
        "target_entropy": "SAC's entropy target; `auto`: −action dim (Box), a fraction of log |A| (Discrete)",
        "log_alpha_min": "lower clamp of SAC's log α after each step (default -5: α ≥ 0.0067, as v5); null: none",
        "log_alpha_max": "upper clamp of SAC's log α (default 2: α ≤ 7.4, as v5); null: none",
        "sil_policy_loss_coef": "weight of the self-imitation policy loss",
        "sil_val_loss_coef": "weight of the self-imitation value loss",
        "training_batch_iter": "gradient steps on each sampled batch",
    },
    "memory": {
        "cross_entropy": "OnPolicyCrossEntropy: train on episodes at or above this quantile of returns (1: all)",
        "name": "the memory class",
        "sil_replay_name": "the original lab's SIL replay class name (SIL and PPOSIL always use their own replay)",
        "batch_size": "transitions per sampled batch (SIL: of the self-imitation replay)",
        "max_size": "capacity in transitions; the oldest are overwritten",
        "use_cer": "Combined Experience Replay: the newest transition is in every batch (Zhang & Sutton 2017)",
        "state_dtype": "dtype the states are stored in; unset: uint8 for images, else float32",
        "frame_once": "store frame-stacked states one frame per step; unset: where the env stacks frames",
        "alpha": "prioritisation exponent α: P(i) ∝ (|δ_i| + ε)^α",
        "epsilon": "ε added to every |TD error| so no priority is 0",
        "importance_sampling": "weight the loss by importance-sampling weights (off in the original lab)",
        "beta": "importance-sampling exponent β at the start",
        "beta_anneal_frame": "frames over which β anneals to 1; unset: no annealing",
    },
    "net": {
        "layer_norm": "MLPNet: LayerNorm after each hidden Linear layer",
        "log_std_init": "state-independent log std of a Gaussian policy, as its initial value",
        "actor_arc": "TorchArcNet in an actor-critic: the actor's body (in place of arc)",
        "critic_arc": "TorchArcNet in an actor-critic: the critic's body (in place of arc)",
        "actor_init_std": "std of the actor head's orthogonal init (an actor-critic's split drops it, as the original)",
        "critic_init_std": "std of the critic head's orthogonal init (an actor-critic's split drops it, as the original)",
        "type": "the net class",
        "clip_grad_val": "clip the gradient norm to this; unset: no clipping",
        "loss_spec": "value or Q loss: `{\"name\": torch.nn loss, ...}`, e.g. `SmoothL1Loss` (Huber)",
        "optim_spec": "optimiser: `{\"name\": \"Adam\", \"lr\": 3e-4, ...}`",
        "lr_scheduler_spec": "learning-rate schedule: a torch.optim.lr_scheduler class or `LinearToZero`; unset: constant",
        "update_type": "target net update: `replace` copies the net, `polyak` blends it in",
        "update_frequency": "frames between target net updates",
        "polyak_coef": "weight of the online net in a polyak update: target ← c · net + (1 − c) · target",
        "gpu": "run the net on a GPU where one is present (`auto` likewise)",
        "shared": "actor-critic: one net with a value head beside the policy heads",
        "use_same_optim": "actor-critic with separate nets: the critic takes the actor's optimiser spec",
        "actor_optim_spec": "optimiser of the actor of an actor-critic; unset: `optim_spec`",
        "critic_optim_spec": "optimiser of the critic of an actor-critic; unset: `optim_spec`",
        "hid_layers_activation": "activation after each hidden layer, e.g. `relu`, `tanh`",
        "out_layer_activation": "activation of the output head(s), one per head in a list; unset: none",
        "init_fn": "weight init, a torch.nn.init function such as `orthogonal_`; unset: torch's default",
        "hid_layers": "widths of the hidden layers (RecurrentNet: accepted and ignored, as in the original)",
        "batch_norm": "batch normalisation after each hidden layer",
        "normalize": "ConvNet: scale uint8 pixels by 1/255 (MLPNet: accepted, no effect)",
        "arc": "TorchArcNet: the torcharc architecture mapping",
        "conv_hid_layers": "conv layers, each [out_channels, kernel, stride, padding, dilation] (the last ones optional)",
        "fc_hid_layers": "widths of the fully connected layers after the conv or recurrent layers",
        "precision": "`bfloat16` runs conv and hidden layers under autocast; weights stay float32",
        "cell_type": "recurrent cell",
        "rnn_hidden_size": "hidden state size of the recurrent layers",
        "rnn_num_layers": "stacked recurrent layers",
        "bidirectional": "bidirectional recurrent layers",
        "seq_len": "observations the net reads at once (sets the env's frame stack)",
    },
    "schedule": {
        "name": ("`no_decay` (start_val throughout), `linear_decay`, `rate_decay` (compounding), "
                 "`periodic_decay` (damped cosine)"),
        "start_val": "value until start_step",
        "end_val": "value from end_step on; unset: start_val",
        "start_step": "step where the decay starts",
        "end_step": "step where the decay ends",
        "frequency": "rate_decay: decays between the steps; periodic_decay: radians covered; unset: their defaults",
        "decay_rate": "rate_decay: factor of each decay; unset: 0.9",
    },
    "env": {
        "normalize_obs": "v5: scale observations by running mean and std (checkpointed, frozen in evaluation)",
        "clip_obs": "v5: clip normalised observations to plus or minus this ('auto': 10 when normalising)",
        "normalize_reward": "v5: scale rewards by the running std of the discounted return (the algorithm's gamma)",
        "clip_reward": "v5: clip normalised rewards to plus or minus this ('auto': 10 when normalising)",
        "image_downsize": "the book's Atari frame size [width, height] (default 84 by 84)",
        "name": "a gymnasium id (old Gym ids are mapped), `package.module:ClassName` or `package.module:EnvId`",
        "num_envs": "copies of the env stepped together (one vector step = num_envs frames)",
        "max_t": "time limit of an episode in steps; unset: the env's own",
        "max_frame": "frames to train for (all envs together)",
        "normalize_state": "normalise observations by their running mean and std",
        "reward_scale": "multiply rewards by this, or `sign` to keep their sign; returns stay raw",
        "frame_op": "stack (`stack`) or concatenate (`concat`) the last `frame_op_len` observations",
        "frame_op_len": "observations in a frame stack",
        "life_loss_info": "Atari: a lost life ends a training episode; unset: on for Atari",
        "repeat_action_probability": "Atari sticky actions probability; unset: the env's default",
        "seed": "accepted from the original lab's specs; sessions are seeded by `meta.random_seed`",
        "autoreset_mode": ("`same_step` (default): an ended episode's env resets in that step; `next_step`: in the "
                           "next, which ignores its action and gives reward 0, and training learns from that step "
                           "as the original lab's did (gymnasium's default; not for Atari or Playground)"),
    },
    "meta": {
        "distributed": "Hogwild parallel training of one global agent by the sessions: `shared` or `synced`",
        "eval_frequency": "frames between eval checkpoints (dataframes, models, resume checkpoint)",
        "log_frequency": "frames between log checkpoints (a train row); unset: eval_frequency",
        "max_session": "sessions per trial, with different seeds, in parallel processes",
        "max_trial": "trials a search samples",
        "rigorous_eval": "episodes played in a separate env at each eval checkpoint; unset: the train rows count",
        "train_mode": "accepted from the original lab's specs; not read",
        "search": "the original lab's search algorithm name; searches run on Ray Tune",
        "search_resources": "resources per search trial, e.g. `{\"cpu\": 2, \"gpu\": 0.25}`; unset: a CPU per session",
        "search_scheduler": "ASHA early stopping, e.g. `{\"grace_period\": 40000, \"reduction_factor\": 3}` (frames)",
        "random_seed": "seed of session 0 (session s gets random_seed + s · env.num_envs, its env copies the seeds after it); unset: a fresh one, recorded",
        "checkpoint_memory": "also checkpoint a replay memory (up to 2 GiB) so that train@ resumes it",
        "trackers": ("experiment trackers beside TensorBoard, e.g. `[\"mlflow\", \"wandb\"]` "
                     "(`pip install 'slm-lab[trackers]'`); each session is one tracker run"),
        "mlflow_uri": ("MLflow store or server, e.g. `sqlite:///mlflow.db` or `http://HOST:5000`; unset: "
                       "MLFLOW_TRACKING_URI, else MLflow's default (`mlflow.db` in the working directory)"),
        "wandb_project": "W&B project; unset: WANDB_PROJECT, else `slm-lab`",
        "wandb_mode": "W&B mode; unset: WANDB_MODE, else `offline` (no account or network; `wandb sync` uploads)",
    },
}
