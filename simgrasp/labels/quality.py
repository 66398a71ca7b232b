"""Label quality of a labeled dataset: counts per split and object, and analytic-vs-physics agreement.

Numpy and json only (reads through `simgrasp.io.labels`). Agreement at a friction mu that both lists
hold: over the verified, valid trials (invalid trials excluded), "force closure at mu" (fc_score <= mu)
is compared with "physical success at mu" (phys_score <= mu). Rates are over the verified sample;
`success_rate_weighted` reweights it to all valid candidates with the sampling weights.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.vocabulary import INVALID
from simgrasp.io import labels as fmt

COUNT_KEYS = ("candidates", "collision_free", "valid", "force_closed", "verified", "invalid", "success", "fail")


def _ratio(a: float, b: float) -> float | None:
    return float(a) / float(b) if b else None


def dataset_quality(dataset: str | Path) -> dict[str, Any]:
    """{"objects": rows per (split, object), "splits": rows per split, "agreement": rows per (split, mu)}."""
    ld = fmt.LabelDataset(dataset)
    counts: dict[tuple[str, str], dict[str, float]] = defaultdict(lambda: defaultdict(float))
    agree: dict[tuple[str, float], dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for sid in ld.scene_ids:
        rec = ld.record(sid)
        L = ld.labels(sid)
        split, names = rec.get("split", "?"), rec.get("objects", [])
        obj_of_point = L.point_object_id
        per_point = int(np.prod(L.grid_shape[1:]))
        flags = L.flags.reshape(len(obj_of_point), per_point)
        fc = L.fc_score.reshape(len(obj_of_point), per_point)
        p = L.cell_indices(L.phys_cell)[0]
        phys_obj = obj_of_point[p]
        fc_v = L.fc_score.reshape(-1)[L.phys_cell]
        inval = L.phys_outcome == INVALID
        succ = np.isfinite(L.phys_score) & ~inval
        for o in range(L.n_objects):
            key = (split, names[o] if o < len(names) else f"object_{o}")
            c = counts[key]
            rows = obj_of_point == o
            f = flags[rows]
            valid = (f & fmt.INVALID_FLAGS) == 0
            c["candidates"] += f.size
            c["collision_free"] += int(((f & (fmt.FLAG_COLLIDES | fmt.FLAG_COLLIDES_PATH)) == 0).sum())
            c["valid"] += int(valid.sum())
            c["force_closed"] += int((valid & np.isfinite(fc[rows])).sum())
            m = phys_obj == o
            c["verified"] += int(m.sum())
            c["invalid"] += int((m & inval).sum())
            c["success"] += int((m & succ).sum())
            c["fail"] += int((m & ~succ & ~inval).sum())
            c["w_success"] += float(L.phys_weight[m & succ].sum())
            c["w_decided"] += float(L.phys_weight[m & ~inval].sum())
        for mu in L.physics_friction:
            if not np.any(np.isclose(L.analytic_friction, mu)):
                continue
            a = agree[(split, float(mu))]
            fcm = fc_v[~inval] <= mu + 1e-6
            phm = L.phys_score[~inval] <= mu + 1e-6
            a["n"] += len(fcm)
            a["fc_success"] += int((fcm & phm).sum())
            a["fc_fail"] += int((fcm & ~phm).sum())
            a["nofc_success"] += int((~fcm & phm).sum())
            a["nofc_fail"] += int((~fcm & ~phm).sum())

    def finish(c: dict[str, float]) -> dict[str, Any]:
        row: dict[str, Any] = {k: int(c.get(k, 0)) for k in COUNT_KEYS}
        row["success_rate"] = _ratio(c.get("success", 0), c.get("success", 0) + c.get("fail", 0))
        row["success_rate_weighted"] = _ratio(c.get("w_success", 0.0), c.get("w_decided", 0.0))
        return row

    objects = [{"split": s, "object": o, **finish(c)} for (s, o), c in sorted(counts.items())]
    split_tot: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for (s, _o), c in counts.items():
        for k, v in c.items():
            split_tot[s][k] += v
    splits = [{"split": s, **finish(c)} for s, c in sorted(split_tot.items())]
    agreement = []
    for (s, mu), a in sorted(agree.items()):
        n = a["n"]
        agreement.append({
            "split": s, "mu": mu, "n": n, **{k: a[k] for k in ("fc_success", "fc_fail", "nofc_success", "nofc_fail")},
            "agreement": _ratio(a["fc_success"] + a["nofc_fail"], n),
            "precision": _ratio(a["fc_success"], a["fc_success"] + a["fc_fail"]),  # P(success | fc)
            "recall": _ratio(a["fc_success"], a["fc_success"] + a["nofc_success"]),  # P(fc | success)
            "success_given_no_fc": _ratio(a["nofc_success"], a["nofc_success"] + a["nofc_fail"]),
        })
    return {"scenes": len(ld.scene_ids), "objects": objects, "splits": splits, "agreement": agreement}


def format_table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """Plain-text table; rate columns (RATE_COLUMNS) as percentages, None as '-'."""
    def cell(c: str, v: Any) -> str:
        if v is None:
            return "-"
        if c in RATE_COLUMNS:
            return f"{100 * v:.1f}%"
        return f"{v:g}" if isinstance(v, float) else str(v)

    body = [[cell(c, r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(b[i]) for b in body]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(v.rjust(w) for v, w in zip(b, widths)) for b in body]
    return "\n".join(lines)


RATE_COLUMNS = {"success_rate", "success_rate_weighted", "agreement", "precision", "recall", "success_given_no_fc"}
