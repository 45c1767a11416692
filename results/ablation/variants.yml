# The ablation's variants (issue 50): each is a hyperparams file and -p overrides of it, trained from scratch for the
# budget in selection_rule.md. start.sh and throughput.py read this file; nothing else names the variants.
full:           # ROA + history + LCP + curriculum: ppo.yml as it is, the reference
  hyperparams: hyperparams/ppo.yml
  params: []
no_roa:         # the actor on [obs, flattened 10-step history], no encoder, no adaptation module
  hyperparams: hyperparams/ppo.yml
  params: [policy_kwargs.use_roa=false]
no_history:     # the actor on the current observation only: no memory at all
  hyperparams: hyperparams/ppo.yml
  params: [policy_kwargs.use_roa=false, policy_kwargs.use_history=false]
lstm:           # sb3-contrib RecurrentPPO, an LSTM on the current observation instead of ROA (LCP on its tick)
  hyperparams: hyperparams/recurrent.yml
  params: []
no_lcp:         # no Lipschitz penalty
  hyperparams: hyperparams/ppo.yml
  params: [lcp.enabled=false]
no_curriculum:  # p = 1 (the hardest task distribution) from the start
  hyperparams: hyperparams/ppo.yml
  params: [curriculum.enabled=false]
