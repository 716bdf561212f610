"""The model-based learner's trials against the sample-efficiency targets.

    python docs/sample-efficiency/targets.py RUN [RUN ...]
"""
import csv
import glob
import json
import pathlib
import statistics as st
import sys

import hrc_asp

rows = []
for folder in sys.argv[1:]:
    facts = json.loads(pathlib.Path(folder, "study.json").read_text(encoding="utf-8"))
    best = hrc_asp.solve(hrc_asp.load_problem(facts["config"]["problem"])).best_wanted_time
    for f in sorted(glob.glob(f"{folder}/trials/model-based-deterministic-seed*.csv")):
        r = list(csv.DictReader(pathlib.Path(f).read_text(encoding="utf-8").splitlines()))
        t = [float(x["deterministic_time"]) for x in r]
        u = [x["unwanted"] == "True" for x in r]
        rows.append((folder.rsplit("/", 1)[-1], f[-6:-4],
                     100 * (st.mean(t[130:150]) - best) / best, sum(u[130:150]),
                     100 * (st.mean(t[250:300]) - best) / best, sum(u[250:300]), sum(u[:300])))
n = len(rows)
print(f"{n} trials; episodes 131-150 within 1 %: {sum(r[2] <= 1 for r in rows)}/{n} "
      f"(mean {st.mean(r[2] for r in rows):.2f} %, worst {max(r[2] for r in rows):.2f} %); "
      f"episodes 251-300 within 0.5 % and none unwanted: "
      f"{sum(r[4] <= 0.5 and r[5] == 0 for r in rows)}/{n} (worst {max(r[4] for r in rows):.2f} %, "
      f"unwanted there {sum(r[5] for r in rows)}); unwanted in 300: mean "
      f"{st.mean(r[6] for r in rows):.1f}, max {max(r[6] for r in rows)} (<= 25: "
      f"{sum(r[6] <= 25 for r in rows)}/{n})")
