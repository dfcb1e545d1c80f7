"""How much of who-goes-first the scene holds (docs/prediction.md): gradient-boosted
trees on the training recordings' samples, scored on the held-out ones, from the pair's
state alone and with the scene around it.

    cargo run -p urbanflow-predict --example yield_scene -- DB samples.csv
    python3 scripts/analysis/yield_scene.py samples.csv   # needs pandas, scikit-learn
"""
import sys

import pandas as pd
from sklearn.ensemble import HistGradientBoostingClassifier

d = pd.read_csv(sys.argv[1])
train, test = d[~d.test], d[d.test]
pair = [f"{w}_{f}" for w in "to" for f in
        ["dconf", "speed", "ax", "s", "inbox", "lane", "ttc"]]
scene = pair + [f"{w}_{f}" for w in "to" for f in
                ["nlane", "gap", "lspeed", "narm", "appr_v", "appr_stop", "appr_n"]]
scene += ["box_n", "box_v", "cross_moving", "between_n", "between_min_gap",
          "t_stand_s", "o_stand_s", "t_moved_ago_s"]
bands = [0, 3, 6, 10, 20, 1e9]
for name, cols in [("pair", pair), ("pair and scene", scene)]:
    m = HistGradientBoostingClassifier(max_iter=300, learning_rate=0.08, random_state=0)
    ok = m.fit(train[cols], train["first"]).predict(test[cols]) == test["first"]
    by = ok.groupby(pd.cut(test.to_conflict_s, bands)).agg(["mean", "size"])
    print(f"{name}: {ok.mean():.3f} over {len(test)} held-out samples;",
          " ".join(f"{k}: {r['mean']:.3f} ({r['size']})" for k, r in by.iterrows()))
