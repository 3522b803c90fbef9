"""The full SAGG-RIAC on the 15-joint arm under three changes of its lower level, 20 seeds x 10,000 actions each
(results/babbling_arm/sagg_riac_sensitivity.json): no exploration phase, eps_max 0.2, and each attempt starting
where the last one ended. python scripts/babbling_sensitivity.py (CPU, ~10 min)."""
import jax, numpy as np, json
from sra import babbling as B
env = B.make_arm("bo2013")
tests = env.sample_reachable(jax.random.PRNGKey(12345), 100)
ev = B.both_errors(env, tests)
out = {}
for label, rc in (("no exploration phase (γ=0)", dict(n_explore=0)), ("ε_max 0.2", dict(eps_max=0.2)),
                  ("from where the last attempt ended", dict(return_to_rest=False))):
    cfg = B.StrategyConfig(sagg_riac=B.SaggRiacConfig(**rc))
    r = B.run_study(env, ["sagg_riac"], ev, range(20), 10000, 1000, cfg, record_goals=False)["sagg_riac"]
    out[label] = {"config": rc, "reach_error": r["reach_error"].mean(0).tolist(), "error": r["error"].mean(0).tolist(),
                  "final_reach_error_sd": float(r["reach_error"][:, -1].std(ddof=1)),
                  "attempts": float(r["stats"]["attempts"][:, -1].mean()), "explorations": float(r["stats"]["explorations"][:, -1].mean()),
                  "reached": float(r["stats"]["reached"][:, -1].mean()), "n_leaves": float(r["stats"]["n_leaves"][:, -1].mean()),
                  "reach_frac_last": float(np.nanmean(r["reach_frac"][:, -1]))}
    print(label, json.dumps(out[label]), flush=True)
json.dump(out, open("results/babbling_arm/sagg_riac_sensitivity.json", "w"), indent=1)
