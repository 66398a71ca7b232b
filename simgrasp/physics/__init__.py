"""Layer 4: MuJoCo grasp trials: protocol, outcomes, physical scores, batched execution.

Importing this package is light. The rooms: `config` (TrialConfig, pure), `results` (outcome and reason
vocabulary, TrialResults; pure), `protocol` (poses and controls), `model` (TrialModel: a scene compiled
for one config), `checks` (table and pre-grasp checks), `crop` (crop geometry), `backend` (rollout
runner), `classify` (the decision rules), `trials` (the engine: `run_trials(model, grasps, ...)`, the
one entry point), `trajectory` (one trial's states for pictures) and `score` (physical scores,
robustness).
"""
