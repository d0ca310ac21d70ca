"""GIFs of the generalist on every held-out set, and of DWA where it fails and the policy does not.

    nice -n 19 .venv/bin/python -m experiments.generalist.gifs

* ``results/generalist_<set>.gif`` — the shipped generalist on the first `EPISODES` held-out
  episodes of each set (lab.server.eval_sets, ``episode_seed(20260, i)``: the table's episodes).
* ``results/dwa_fails_<set>.gif`` and ``results/generalist_where_dwa_fails_<set>.gif`` — for the
  sets where DWA fails most (`CONTRASTS`), the first held-out episode DWA does not finish and the
  generalist does, driven by each (`lab render --eval-set SET --first K` draws the same one).

Prints, per contrast, the episode and both outcomes.
"""

from __future__ import annotations

from pathlib import Path

from experiments.nav.table import HELDOUT_EPISODES, HELDOUT_SEED
from lab.server import EVAL_SETS, checkpoint_config, eval_set, evaluate, load_policy
from lab.server.policies import resolve_policy
from lab.server.render import render_episodes

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
POLICY = "generalist"
EPISODES = 3
CONTRASTS = ("escape", "moving", "rooms")
GIF = {"seed": HELDOUT_SEED, "every": 4, "size_px": 240}


def outcomes(policy: str, set_name: str) -> list[str]:
    """Each held-out episode's outcome for ``policy`` on ``set_name`` (the table's episodes)."""
    path = resolve_policy(policy)
    chosen = eval_set(set_name)
    cfg = chosen.configure(checkpoint_config(path))
    result = evaluate(
        load_policy(path), chosen.worlds(), episodes=HELDOUT_EPISODES, seed=HELDOUT_SEED, config=cfg
    )
    return [r.outcome for r in sorted(result.records, key=lambda r: r.index)]


def main() -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    policy = resolve_policy(POLICY)
    for name in EVAL_SETS:
        out = RESULTS / f"{POLICY}_{name}.gif"
        done = render_episodes(policy, out, eval_set=name, episodes=EPISODES, **GIF)
        print(f"{out.name}: {', '.join(ep.outcome for ep in done)}", flush=True)
    for name in CONTRASTS:
        ours, dwa = outcomes(POLICY, name), outcomes("DWA", name)
        k = next((i for i, (a, b) in enumerate(zip(ours, dwa, strict=True))
                  if a == "goal" and b != "goal"), None)  # fmt: skip
        if k is None:
            print(f"{name}: no episode where DWA fails and the generalist does not")
            continue
        for who, stem in (("DWA", "dwa_fails"), (POLICY, f"{POLICY}_where_dwa_fails")):
            out = RESULTS / f"{stem}_{name}.gif"
            render_episodes(resolve_policy(who), out, eval_set=name, first=k, **GIF)
        print(f"{name}: episode {k}: DWA {dwa[k]}, generalist {ours[k]}", flush=True)


if __name__ == "__main__":
    main()
